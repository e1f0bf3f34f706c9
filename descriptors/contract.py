"""The contract every descriptor meets, as a function (``mrsim descriptors check NAME``).

The same properties the parametrised test over the built-in descriptors checks
(``tests/descriptors/test_contract.py``), run on scikit-image's bundled ``camera`` picture:
it builds with the wire size it was registered with, returns the right shape and dtype,
gives the same output twice (a new instance, copied inputs), and handles empty input.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from descriptors.errors import DescriptorError

N_CORNERS = 200


@dataclass(frozen=True)
class CheckResult:
    check: str
    ok: bool
    detail: str


def contract_image() -> np.ndarray:
    """A real grey photograph (512 x 512, shipped with scikit-image; nothing is downloaded)."""
    import skimage.data

    return np.ascontiguousarray(skimage.data.camera(), dtype=np.uint8)


def _width(descriptor) -> tuple[int, type]:
    return (descriptor.bits // 8, np.uint8) if descriptor.binary else (descriptor.dims, np.float32)


def _shape(descriptor, info, image, kp) -> str:
    kept, desc = descriptor.compute(image, kp)
    kept, desc = np.asarray(kept), np.asarray(desc)
    width, dtype = _width(descriptor)
    if (info.bits, info.binary) != (descriptor.bits, descriptor.binary):
        raise AssertionError(f"registered bits={info.bits} binary={info.binary}, built "
                             f"bits={descriptor.bits} binary={descriptor.binary}")
    if not descriptor.binary and descriptor.bits != 32 * descriptor.dims:
        raise AssertionError(f"float descriptor of {descriptor.dims} dims says bits={descriptor.bits}")
    if kept.dtype != np.int64 or kept.ndim != 1:
        raise AssertionError(f"kept has shape {kept.shape} dtype {kept.dtype}, expected (K,) int64")
    if desc.shape != (len(kept), width) or desc.dtype != dtype:
        raise AssertionError(f"descriptors have shape {desc.shape} dtype {desc.dtype}, expected "
                             f"({len(kept)}, {width}) {np.dtype(dtype).name}")
    if len(kept) < 0.5 * len(kp):
        raise AssertionError(f"described only {len(kept)} of {len(kp)} corners away from the border")
    return (f"{len(kept)} of {len(kp)} corners described, ({len(kept)}, {width}) "
            f"{np.dtype(dtype).name}, {descriptor.bits} bits each")


def _deterministic(make, image, kp) -> str:
    k1, d1 = make().compute(image, kp)
    k2, d2 = make().compute(image.copy(), kp.copy())
    if not (np.array_equal(k1, k2) and np.array_equal(d1, d2)):
        raise AssertionError("two instances gave different outputs for the same input")
    return "a new instance, copied inputs: identical output"


def _empty(descriptor, image) -> str:
    width, _ = _width(descriptor)
    for empty in (np.empty((0, 2), np.float32), []):
        kept, desc = descriptor.compute(image, empty)
        if np.asarray(kept).shape != (0,) or np.asarray(desc).shape != (0, width):
            raise AssertionError(f"no keypoints gave kept {np.asarray(kept).shape}, descriptors "
                                 f"{np.asarray(desc).shape}; expected (0,) and (0, {width})")
    return f"no keypoints: (0,) and (0, {width})"


def check_descriptor(registry, name: str, image: np.ndarray | None = None) -> list[CheckResult]:
    """Run the contract on ``name``; every check is run, each gives one line."""
    from descriptors.corners import detect_corners

    try:
        info = registry.info(name)
        descriptor = registry.make(name)
    except DescriptorError as exc:
        return [CheckResult("builds", False, str(exc))]
    image = contract_image() if image is None else image
    kp = detect_corners(image, N_CORNERS)
    results = [CheckResult("builds", True, f"{info.origin}: {info.bits} bits, "
                                           f"{'binary' if info.binary else 'float32'}")]
    checks: list[tuple[str, Callable[[], str]]] = [
        ("output shape and wire size", lambda: _shape(descriptor, info, image, kp)),
        ("deterministic", lambda: _deterministic(lambda: registry.make(name), image, kp)),
        ("empty input", lambda: _empty(descriptor, image)),
    ]
    for check, run in checks:
        try:
            results.append(CheckResult(check, True, run()))
        except (AssertionError, DescriptorError) as exc:
            results.append(CheckResult(check, False, str(exc)))
    return results
