"""A trained patch network from a file: ``descriptor: torchscript:path/to/net.pt``.

The file is a TorchScript module (``torch.jit.script(net).save(path)`` or ``torch.jit.trace``)
that maps ``(N, 1, 32, 32)`` float32 grey patches (values 0..255, cut at 32 image pixels around
each keypoint, as the shipped CNNs see them) to ``(N, D)`` floats. By default the descriptor
is D float32 values (L2 matching, 32 D bits on the wire); ``torchscript:PATH?binary=true``
takes the signs, packed into D bits (Hamming matching; D a multiple of 8). ``PATH`` is relative
to the working directory. Its digest (the file's content) keys the cached features and the
vocabulary built for it.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from descriptors.base import Descriptor
from descriptors.errors import DescriptorError

PREFIX = "torchscript:"
PATCH_PX = 32
SUPPORT_PX = 32.0
ORIGIN = "TorchScript file"


@dataclass(frozen=True)
class TorchScriptSpec:
    path: Path
    binary: bool


def parse_name(name: str) -> TorchScriptSpec:
    """``torchscript:PATH[?binary=true|false]`` -> its path and kind (bad options: one line)."""
    body = name[len(PREFIX):]
    path, _, query = body.partition("?")
    if not path:
        raise DescriptorError(f"descriptor '{name}': give a file, e.g. torchscript:nets/my.pt")
    binary = False
    for option in filter(None, query.split("&")):
        key, _, value = option.partition("=")
        if key != "binary" or value.lower() not in ("", "true", "false"):
            raise DescriptorError(f"descriptor '{name}': unknown option '{option}'; allowed: "
                                  f"binary=true, binary=false")
        binary = value.lower() != "false"
    return TorchScriptSpec(Path(path), binary)


def file_digest(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()[:16]


def load_module(name: str, path: Path):
    """The TorchScript module of ``path`` and its output size D, probed on two patches."""
    import torch

    if not path.is_file():
        raise DescriptorError(f"descriptor '{name}': TorchScript file {path} does not exist")
    try:
        module = torch.jit.load(str(path), map_location="cpu").eval()
    except Exception as exc:  # noqa: BLE001 - any load failure means "not TorchScript"
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise DescriptorError(f"descriptor '{name}': {path} is not a TorchScript file "
                              f"(save one with torch.jit.script(net).save(path)): {first}") from None
    probe = torch.zeros((2, 1, PATCH_PX, PATCH_PX), dtype=torch.float32)
    try:
        with torch.inference_mode():
            out = module(probe)
    except Exception as exc:  # noqa: BLE001 - e.g. a net made for 64x64 patches
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise DescriptorError(f"descriptor '{name}': {path} does not take (N, 1, {PATCH_PX}, "
                              f"{PATCH_PX}) grey patches: {first[:200]}") from None
    if not isinstance(out, torch.Tensor) or out.ndim != 2 or out.shape[0] != 2 or out.shape[1] < 1:
        shape = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
        raise DescriptorError(f"descriptor '{name}': {path} maps (2, 1, {PATCH_PX}, {PATCH_PX}) "
                              f"patches to {shape}; expected (2, D) floats")
    return module, int(out.shape[1])


class TorchScriptDescriptor(Descriptor):
    """A TorchScript patch network at the keypoints (1 CPU thread, batches of 64 patches)."""

    def __init__(self, module, dims: int, binary: bool, threads: int = 1) -> None:
        from descriptors.cnn import _Traced
        from descriptors.patches import support_border_px

        self.net = _Traced(module, dims)
        self.dims = dims
        self.binary = binary
        self.bits = dims if binary else 32 * dims
        self.threads = threads
        self.border_px = support_border_px(SUPPORT_PX)
        self.params = sum(p.numel() for p in module.parameters())

    def compute(self, image, keypoints_xy):
        from descriptors.classical import check_keypoints, inside_border
        from descriptors.cnn import describe_patches, pack_signs
        from descriptors.corners import check_grey_image
        from descriptors.patches import extract_patches

        image = check_grey_image(image)
        kp = check_keypoints(keypoints_xy)
        kept = inside_border(kp, image.shape, self.border_px)
        patches = extract_patches(image, kp[kept], support_px=SUPPORT_PX, patch_px=PATCH_PX)
        real = describe_patches(self.net, patches, threads=self.threads)
        return kept, (pack_signs(real) if self.binary else np.ascontiguousarray(real, np.float32))


def register_file(registry, name: str) -> None:
    """Register ``torchscript:...`` ``name`` in ``registry`` (the file is loaded once here)."""
    spec = parse_name(name)
    module, dims = load_module(name, spec.path)
    if spec.binary and dims % 8:
        raise DescriptorError(f"descriptor '{name}': binary codes need D a multiple of 8, "
                              f"{spec.path} gives D={dims}")

    def factory(module=module, dims=dims, binary=spec.binary):
        return TorchScriptDescriptor(module, dims, binary)

    kind = "sign bits" if spec.binary else "float32"
    registry.register(name, factory, bits=dims if spec.binary else 32 * dims, binary=spec.binary,
                      summary=f"TorchScript patch net {spec.path}, {dims}-D {kind}",
                      origin=ORIGIN, digest=file_digest(spec.path))
