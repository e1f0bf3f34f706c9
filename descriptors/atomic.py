"""Atomic file writes for the descriptors package (which never imports mrsim): a temp file beside
the target (``.<name>.<random><suffix>``), then ``os.replace``. On any error or Ctrl-C the temp
file is removed and the target is untouched; the file ends up mode 0644 (``mkstemp`` makes 0600).
Same contract as ``mrsim.atomic``."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

FILE_MODE = 0o644


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temp path beside ``path`` for a writer that wants a file name (``torch.save``,
    ``np.savez``); when the block ends without error it replaces ``path``. The temp name keeps
    ``path``'s suffix unless ``suffix`` is given (``np.savez`` appends ``.npz`` otherwise)."""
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


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (``\\n`` line ends)."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="\n") as f:
            f.write(text)
