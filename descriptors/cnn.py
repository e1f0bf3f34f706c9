"""CNN descriptors behind the :class:`~descriptors.base.Descriptor` interface.

Patches are cut at the model's fixed support around each keypoint, described by the network on
a small, explicit number of CPU threads, and returned either as float32 rows or, for binary
models, as the signs B(k) = -1 if R(k) <= 0 else 1 packed into bits (bit set for +1).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from descriptors.base import Descriptor
from descriptors.classical import check_keypoints, inside_border
from descriptors.corners import check_grey_image
from descriptors.patches import extract_patches, support_border_px

DEFAULT_THREADS = 1
# Patches per forward pass. 64 keeps a layer's activations (64 x 32 x 32 x 32 float32 = 8 MB)
# near the cache: 1.3x (HardNet) to 2.6x (HyNet) faster than 1,024 per pass on this CPU, and the
# outputs are bit-identical (benchmarks/bench_descriptors.py).
BATCH_PATCHES = 64


def describe_patches(net, patches: np.ndarray, *, threads: int = DEFAULT_THREADS) -> np.ndarray:
    """Run ``net`` (eval mode) over (N, P, P) uint8 patches; returns (N, D) float32."""
    import torch

    from descriptors.inference import torch_threads

    patches = np.asarray(patches)
    n = patches.shape[0]
    dims = int(net.descriptor_dims)
    if n == 0:
        return np.empty((0, dims), np.float32)
    out = np.empty((n, dims), np.float32)
    with torch.inference_mode(), torch_threads(threads):
        for start in range(0, n, BATCH_PATCHES):
            chunk = torch.from_numpy(patches[start : start + BATCH_PATCHES]).unsqueeze(1).float()
            out[start : start + BATCH_PATCHES] = net(chunk).numpy()
    return out


class _Traced:
    """A frozen TorchScript module with the attributes ``describe_patches`` reads."""

    def __init__(self, module, descriptor_dims: int):
        self.module = module
        self.descriptor_dims = descriptor_dims

    def __call__(self, x):
        return self.module(x)


def _optimised(net):
    import warnings

    import torch

    patch_px = int(net.patch_px)
    probe = torch.from_numpy(
        np.random.default_rng(0).integers(0, 256, (16, 1, patch_px, patch_px)).astype(np.float32))
    try:
        with torch.inference_mode(False), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            traced = torch.jit.optimize_for_inference(torch.jit.trace(net.eval(), probe))
        with torch.inference_mode():
            same = torch.allclose(traced(probe), net(probe), atol=1e-4)
    except Exception:  # noqa: BLE001 - any tracing failure falls back to the eager network
        return net
    return _Traced(traced, int(net.descriptor_dims)) if same else net


def pack_signs(descriptors: np.ndarray) -> np.ndarray:
    """(N, D) real descriptors -> (N, D / 8) uint8, bit k set where R(k) > 0."""
    return np.packbits(np.asarray(descriptors) > 0, axis=1)


class CnnDescriptor(Descriptor):
    """A patch network (eval mode) as a keypoint descriptor."""

    def __init__(
        self, net, *, name: str, binary: bool, support_px: float, threads: int = DEFAULT_THREADS
    ) -> None:
        from descriptors.inference import fold_batchnorm, fuse_frn_tlu

        self.name = name
        self.dims = int(net.descriptor_dims)
        self.binary = binary
        self.bits = self.dims if binary else 32 * self.dims
        self.support_px = float(support_px)
        self.border_px = support_border_px(support_px)
        self.threads = threads
        self.params = sum(p.numel() for p in net.parameters())  # as trained, before folding
        self.net = fuse_frn_tlu(fold_batchnorm(net))
        self._fast = None  # the traced, frozen network (built on first use)

    def _inference_net(self):
        """The network as TorchScript frozen for inference (oneDNN-fused convolutions: 5-7x
        faster for the depthwise-separable student on one CPU thread), checked against the
        eager network on a probe batch; the eager network when tracing is not possible."""
        if self._fast is None:
            self._fast = _optimised(self.net)
        return self._fast

    def describe_patches(self, patches: np.ndarray) -> np.ndarray:
        real = describe_patches(self._inference_net(), patches, threads=self.threads)
        return pack_signs(real) if self.binary else real

    def compute(self, image, keypoints_xy):
        image = check_grey_image(image)
        kp = check_keypoints(keypoints_xy)
        kept = inside_border(kp, image.shape, self.border_px)
        patches = extract_patches(image, kp[kept], support_px=self.support_px, patch_px=self.net.patch_px)
        return kept, self.describe_patches(patches)


def load_cnn_descriptor(weights_file: str | Path, *, binary: bool, threads: int = DEFAULT_THREADS) -> CnnDescriptor:
    """A :class:`CnnDescriptor` from a weights file (missing or corrupt -> DescriptorError)."""
    from descriptors.weights import load_weights

    net, info = load_weights(Path(weights_file))
    return CnnDescriptor(net, name=info.name, binary=binary, support_px=info.support_px, threads=threads)
