"""Descriptors from outside the project: installed packages register them by entry point.

A package declares, in its ``pyproject.toml``::

    [project.entry-points."mrsim.descriptors"]
    rp64sift = "my_package.module:PLUGIN"

where ``PLUGIN`` is a :class:`DescriptorPlugin` (a factory with the wire size and kind), or a
:class:`~descriptors.base.Descriptor` subclass whose class attributes give ``bits`` and
``binary``. :func:`register_entry_points` adds them to a registry with their origin (the
package and its version). Plugin descriptors are built and run behind
:class:`CheckedDescriptor`: a factory that raises, a descriptor that lies about its wire size
or returns the wrong shape is one :class:`~descriptors.errors.DescriptorError` naming the
plugin, its package and what was wrong, never a traceback from inside a simulation.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from descriptors.base import Descriptor
from descriptors.errors import DescriptorError

GROUP = "mrsim.descriptors"


@dataclass(frozen=True)
class DescriptorPlugin:
    """What an entry point of the ``mrsim.descriptors`` group points at.

    ``factory()`` builds a new :class:`Descriptor` whose ``bits`` and ``binary`` equal these.
    ``weights`` (a file) and ``version`` (bump it when the output changes) go into the
    descriptor's digest, which keys its cached features and vocabulary."""

    factory: Callable[[], Descriptor]
    bits: int
    binary: bool
    summary: str = ""
    weights: str | Path | None = None
    version: str = ""


@dataclass(frozen=True)
class PluginEntry:
    """One entry point found: its name, the package that declares it, and how to load it."""

    name: str
    package: str  # "distribution version", or "unknown package"
    load: Callable[[], object]


def find_entry_points(group: str) -> list[PluginEntry]:
    """The entry points of ``group`` in every installed distribution (a distribution seen twice
    on ``sys.path`` counts once)."""
    from importlib.metadata import entry_points

    seen: set[tuple[str, str, str]] = set()
    out = []
    for ep in entry_points(group=group):
        dist = getattr(ep, "dist", None)
        package = f"{dist.name} {dist.version}" if dist is not None else "unknown package"
        key = (ep.name, ep.value, package)
        if key not in seen:
            seen.add(key)
            out.append(PluginEntry(ep.name, package, ep.load))
    return out


def group_by_name(entries: Iterable[PluginEntry], taken: dict[str, str]) -> tuple[
        dict[str, PluginEntry], dict[str, str]]:
    """Split entries into ``name -> entry`` and ``name -> problem`` for names declared twice
    (by two packages, or by a package and ``taken``: name -> who has it already)."""
    by_name: dict[str, list[str]] = {}
    found: dict[str, PluginEntry] = {}
    for e in entries:
        by_name.setdefault(e.name, []).append(e.package)
        found[e.name] = e
    problems = {}
    for name, packages in by_name.items():
        owners = ([taken[name]] if name in taken else []) + packages
        if len(owners) > 1:
            problems[name] = (f"plugin '{name}' is declared twice, by {' and by '.join(owners)}; "
                              f"uninstall one of them")
            found.pop(name)
    return found, problems


def label(name: str, origin: str) -> str:
    return f"descriptor plugin '{name}' ({origin})"


def as_plugin(obj: object, name: str, origin: str) -> DescriptorPlugin:
    """The :class:`DescriptorPlugin` an entry point loaded (a Descriptor subclass is one)."""
    if isinstance(obj, DescriptorPlugin):
        return obj
    if isinstance(obj, type) and issubclass(obj, Descriptor):
        summary = (obj.__doc__ or "").strip().splitlines()[0] if obj.__doc__ else ""
        return DescriptorPlugin(obj, bits=int(obj.bits), binary=bool(obj.binary), summary=summary)
    raise DescriptorError(f"{label(name, origin)}: the entry point gives {type(obj).__name__}; "
                          f"expected a descriptors.plugins.DescriptorPlugin or a Descriptor "
                          f"subclass")


def plugin_digest(plugin: DescriptorPlugin, origin: str) -> str:
    """16 hex digits over the package, its version, the plugin's version and weights file."""
    h = hashlib.sha256(f"{origin}|{plugin.version}".encode())
    if plugin.weights is not None:
        path = Path(plugin.weights)
        if not path.is_file():
            raise DescriptorError(f"weights file {path} does not exist")
        with open(path, "rb") as f:
            h.update(hashlib.file_digest(f, "sha256").digest())
    return h.hexdigest()[:16]


def register_entry_points(registry, entries: Iterable[PluginEntry] | None = None) -> None:
    """Register every ``mrsim.descriptors`` plugin; one that cannot be loaded, or whose name is
    taken, is kept as a problem of that name (using the name raises it; other names work)."""
    entries = find_entry_points(GROUP) if entries is None else list(entries)
    taken = {n: "the built-in descriptors" for n in registry.names()}
    found, problems = group_by_name(entries, taken)
    for name, problem in problems.items():
        registry.add_problem(name, problem)
    for name, entry in found.items():
        try:
            plugin = as_plugin(entry.load(), name, entry.package)
            digest = plugin_digest(plugin, entry.package)
            registry.register(name, plugin.factory, bits=plugin.bits, binary=plugin.binary,
                              summary=plugin.summary, origin=entry.package, digest=digest)
        except DescriptorError as exc:
            text = str(exc)
            registry.add_problem(name, text if text.startswith("descriptor plugin") else
                                 f"{label(name, entry.package)}: {text}")
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not break the others
            registry.add_problem(name, f"{label(name, entry.package)}: loading it raised "
                                       f"{type(exc).__name__}: {exc}".splitlines()[0])


def build_checked(name: str, origin: str, factory: Callable[[], Descriptor], bits: int,
                  binary: bool) -> CheckedDescriptor:
    """Build a plugin descriptor; a factory that raises or lies is one DescriptorError."""
    try:
        inner = factory()
    except DescriptorError as exc:
        raise DescriptorError(f"{label(name, origin)}: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - the plugin's bug, reported as one line
        raise DescriptorError(f"{label(name, origin)}: its factory raised "
                              f"{type(exc).__name__}: {exc}".splitlines()[0]) from None
    if not isinstance(inner, Descriptor):
        raise DescriptorError(f"{label(name, origin)}: its factory returned "
                              f"{type(inner).__name__}, not a descriptors.Descriptor")
    if int(inner.bits) != bits or bool(inner.binary) != binary:
        raise DescriptorError(
            f"{label(name, origin)}: registered as bits={bits} binary={binary}, its factory "
            f"built bits={inner.bits} binary={inner.binary}")
    return CheckedDescriptor(inner, name, origin)


class CheckedDescriptor(Descriptor):
    """A plugin descriptor whose inputs and outputs are checked at every ``compute``."""

    def __init__(self, inner: Descriptor, name: str, origin: str) -> None:
        self.inner = inner
        self.name = name
        self.origin = origin
        self.bits = int(inner.bits)
        self.binary = bool(inner.binary)
        self.dims = self.bits if self.binary else int(inner.dims)
        if not self.binary and self.bits != 32 * self.dims:
            raise DescriptorError(f"{label(name, origin)}: a float descriptor of {self.dims} "
                                  f"dims costs {32 * self.dims} bits, it says bits={self.bits}")

    def __getattr__(self, attr: str):  # params, threads, describe_patches, ...
        if attr == "inner":
            raise AttributeError(attr)
        return getattr(self.inner, attr)

    def compute(self, image, keypoints_xy):
        from descriptors.classical import check_keypoints
        from descriptors.corners import check_grey_image

        image = check_grey_image(image)
        kp = check_keypoints(keypoints_xy)
        try:
            kept, desc = self.inner.compute(image, kp)
        except Exception as exc:  # noqa: BLE001 - the plugin's bug, reported as one line
            raise DescriptorError(f"{label(self.name, self.origin)}: compute raised "
                                  f"{type(exc).__name__}: {exc}".splitlines()[0]) from None
        return self._checked(np.asarray(kept), np.asarray(desc), len(kp))

    def _checked(self, kept: np.ndarray, desc: np.ndarray, n: int):
        where = label(self.name, self.origin)
        if kept.ndim != 1 or (kept.size and kept.dtype.kind not in "iu"):
            raise DescriptorError(f"{where}: kept must be a 1-D integer array, got shape "
                                  f"{kept.shape} dtype {kept.dtype}")
        if kept.size and (kept.min() < 0 or kept.max() >= n or len(np.unique(kept)) != len(kept)):
            raise DescriptorError(f"{where}: kept must hold distinct indices into the {n} "
                                  f"keypoints, got values {kept.min()}..{kept.max()}")
        width, dtype = (self.bits // 8, np.uint8) if self.binary else (self.dims, np.float32)
        if desc.shape != (len(kept), width) or desc.dtype != dtype:
            raise DescriptorError(
                f"{where}: returned descriptors of shape {desc.shape} dtype {desc.dtype}; its "
                f"wire size bits={self.bits} binary={self.binary} means ({len(kept)}, {width}) "
                f"{np.dtype(dtype).name}")
        if not self.binary and not np.all(np.isfinite(desc)):
            raise DescriptorError(f"{where}: returned non-finite descriptor values")
        return kept.astype(np.int64, copy=False), desc
