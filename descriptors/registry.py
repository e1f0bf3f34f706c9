"""Descriptor registry in Gymnasium's manner: ``register`` a factory under a name, ``make`` it.

Tests build their own :class:`DescriptorRegistry`; :func:`default_registry` returns the built-in
one with the installed plugins (entry point group ``mrsim.descriptors``, see
:mod:`descriptors.plugins`), built on first call. A ``torchscript:PATH`` name is registered when
first asked for (:mod:`descriptors.torchscript`). Every entry knows its origin (``built-in``, the
plugin's package and version, or ``TorchScript file``) and, for plugins, a digest of the package
version and weights that keys caches and vocabularies.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from descriptors.base import Descriptor
from descriptors.errors import DescriptorError, did_you_mean


BUILT_IN = "built-in"


@dataclass(frozen=True)
class DescriptorInfo:
    name: str
    bits: int  # wire size of one descriptor
    binary: bool  # packed uint8 + Hamming, else float32 + L2
    summary: str = ""
    origin: str = BUILT_IN  # "built-in", "<package> <version>" or "TorchScript file"
    digest: str | None = None  # plugins: package version + weights (keys caches, vocabularies)


class DescriptorRegistry:
    """Names -> descriptor factories, with their wire size known before anything is built."""

    def __init__(self) -> None:
        self._factories: dict[str, Callable[[], Descriptor]] = {}
        self._info: dict[str, DescriptorInfo] = {}
        self._problems: dict[str, str] = {}  # plugin name -> why it cannot be used

    def register(
        self, name: str, factory: Callable[[], Descriptor], *, bits: int, binary: bool, summary: str = "",
        origin: str = BUILT_IN, digest: str | None = None,
    ) -> None:
        if not name or not isinstance(name, str):
            raise DescriptorError(f"descriptor name must be a non-empty string, got {name!r}")
        if name in self._factories:
            raise DescriptorError(f"descriptor '{name}' is already registered")
        if bits <= 0 or bits % 8:
            raise DescriptorError(f"bits of '{name}' must be a positive multiple of 8, got {bits}")
        self._factories[name] = factory
        self._info[name] = DescriptorInfo(name=name, bits=int(bits), binary=bool(binary),
                                          summary=summary, origin=origin, digest=digest)

    def add_problem(self, name: str, problem: str) -> None:
        """Mark ``name`` as a plugin that cannot be used; using it raises ``problem``."""
        self._factories.pop(name, None)
        self._info.pop(name, None)
        self._problems[name] = problem

    def problems(self) -> dict[str, str]:
        return dict(self._problems)

    def _check_known(self, name: str) -> None:
        if name in self._problems:
            raise DescriptorError(self._problems[name])
        if name not in self._factories and isinstance(name, str) and name.startswith("torchscript:"):
            from descriptors.torchscript import register_file

            register_file(self, name)
        if name not in self._factories:
            known = ", ".join(self.names()) or "(none)"
            raise DescriptorError(
                f"unknown descriptor '{name}'{did_you_mean(name, self.names())}; known: {known}"
            )

    def make(self, name: str) -> Descriptor:
        """Build a new descriptor instance; its ``bits`` and ``binary`` match the registration."""
        self._check_known(name)
        info = self._info[name]
        if info.origin != BUILT_IN:
            from descriptors.plugins import build_checked

            return build_checked(name, info.origin, self._factories[name], info.bits, info.binary)
        descriptor = self._factories[name]()
        if descriptor.bits != info.bits or descriptor.binary != info.binary:
            raise RuntimeError(
                f"descriptor '{name}' built with bits={descriptor.bits} binary={descriptor.binary}, "
                f"registered as bits={info.bits} binary={info.binary}"
            )
        descriptor.name = name
        return descriptor

    def names(self) -> list[str]:
        return sorted(self._factories)

    def info(self, name: str) -> DescriptorInfo:
        self._check_known(name)
        return self._info[name]

    def __contains__(self, name: object) -> bool:
        return name in self._factories

    def origin(self, name: str) -> str:
        return self.info(name).origin


def register_classical(registry: DescriptorRegistry) -> None:
    from descriptors import classical

    registry.register(
        "orb256", classical.OrbDescriptor, bits=256, binary=True,
        summary="OpenCV ORB (oriented BRIEF) at the given keypoints",
    )
    registry.register(
        "brief256", classical.BriefDescriptor, bits=256, binary=True,
        summary="BRIEF 256-bit, upright, 48 px smoothed patch (as VINS-Mono)",
    )
    registry.register(
        "sift128", classical.SiftDescriptor, bits=4096, binary=False,
        summary="OpenCV SIFT 128-D float32 over a 32 px window",
    )


# name -> (descriptor dims, binary, summary); weights in descriptors/weights/<name>.pt
CNN_MODELS: dict[str, tuple[int, bool, str]] = {
    "student64": (64, True, "distilled student (depthwise separable), 64-bit sign code"),
    "student64-nodistill": (64, True, "the same student trained without distillation, 64 bits"),
    # the weights shipped as student64 / student64-nodistill before issue 12, byte for byte
    "student64-v1": (64, True, "student64 as shipped before issue 12 (teacher128, 1,500 steps)"),
    "student64-nodistill-v1": (64, True, "student64-nodistill as shipped before issue 12"),
    "teacher128": (128, False, "HyNet-like teacher (FRN + TLU), 128-D float32"),
    "hardnet64": (64, True, "HardNet with a 64-D last layer, 64-bit sign code"),
    "sosnet64": (64, True, "SOSNet with a 64-D last layer, 64-bit sign code"),
    "hynet64": (64, True, "HyNet with a 64-D last layer, 64-bit sign code"),
    "tfeat128": (128, False, "TFeat trained on real UBC patches (converted, MIT), 128-D float32"),
    "hardtfeat128": (128, False, "TFeat layout trained with the HardNet loss on UBC (converted, MIT), 128-D float32"),
}


def register_cnn(registry: DescriptorRegistry, weights_dir: Path | None = None) -> None:
    """Register the shipped CNN models; a missing weights file fails at ``make`` naming it."""
    from descriptors.weights import WEIGHTS_DIR

    folder = weights_dir or WEIGHTS_DIR
    for name, (dims, binary, summary) in CNN_MODELS.items():
        registry.register(
            name,
            functools.partial(_make_cnn, folder / f"{name}.pt", binary),
            bits=dims if binary else 32 * dims,
            binary=binary,
            summary=summary,
        )


def _make_cnn(weights_file: Path, binary: bool) -> Descriptor:
    from descriptors.cnn import load_cnn_descriptor

    return load_cnn_descriptor(weights_file, binary=binary)


@functools.lru_cache(maxsize=1)
def default_registry() -> DescriptorRegistry:
    """The built-in registry (classical descriptors and the shipped CNN models) with the
    installed plugins."""
    from descriptors.plugins import register_entry_points

    registry = DescriptorRegistry()
    register_classical(registry)
    register_cnn(registry)
    register_entry_points(registry)
    return registry
