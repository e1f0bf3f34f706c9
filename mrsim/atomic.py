"""Atomic file writes, the one helper every module of mrsim uses: a temp file beside the target
(``.<name>.<random><suffix>``), then ``os.replace``. On any error or Ctrl-C the temp file is
removed and the target is untouched; the file ends up mode 0644 (``mkstemp`` creates 0600)."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

FILE_MODE = 0o644


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temp path beside ``path`` for a writer that wants a file name (``savefig``,
    ``to_parquet``, ``np.savez``); when the block ends without error it replaces ``path``.
    The temp name keeps ``path``'s suffix unless ``suffix`` is given, so writers that pick a
    format by extension still do."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.",
                               suffix=path.suffix if suffix is None else suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write(path: str | os.PathLike, write: Callable[[IO], None], *, text: bool = False,
                 suffix: str = ".tmp") -> None:
    """Create ``path`` through ``write(file)`` atomically (binary file unless ``text``)."""
    with atomic_path(path, suffix=suffix) as tmp:
        with open(tmp, "w" if text else "wb", **({"newline": "\n"} if text else {})) as f:
            write(f)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (``\\n`` line ends)."""
    atomic_write(path, lambda f: f.write(text), text=True)
