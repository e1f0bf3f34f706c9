"""The project version a run was made with: the package version plus a digest of the code.

``mrsim 0.1.0+src.5f3baa5b98b8`` — the version in ``mrsim/__init__.py`` and the first 12 hex
digits of a SHA-256 over every ``.py`` file of the three packages (``mrsim``, ``netmodels``,
``descriptors``: relative path and bytes, in sorted order). Two checkouts have the same project
version exactly when their Python code is the same, committed or not, whatever git says; the
data files a run reads (vocabularies, weights) have digests of their own (the run store's
``assets``). ``run.json`` records it as ``project``, and a sweep's workers refuse to run when
theirs differs from the client's.

A worker computes it once, when it first runs a task (the code it then loads); the client
computes it again at the start of every sweep. So editing the code under running workers, or
updating a node's checkout without restarting its workers, fails their runs with one line.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

PACKAGES = ("mrsim", "netmodels", "descriptors")


def package_roots(packages: tuple[str, ...] = PACKAGES) -> list[Path]:
    """The folders this interpreter imports ``packages`` from (absent ones left out)."""
    import importlib.util

    roots = []
    for name in packages:
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.submodule_search_locations:
            roots.append(Path(next(iter(spec.submodule_search_locations))))
    return roots


def source_digest(roots: list[Path]) -> str:
    """SHA-256 (hex) over the ``.py`` files under each package folder of ``roots``."""
    h = hashlib.sha256()
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            rel = path.relative_to(root.parent).as_posix()
            h.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def project_version() -> str:
    """This process's project version (computed once; ``project_version.cache_clear()``
    makes the next call read the code again)."""
    from mrsim import __version__

    return f"{__version__}+src.{source_digest(package_roots())[:12]}"
