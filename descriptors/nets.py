"""CNN patch descriptors as ``nn.Module`` s in kornia's manner.

Every network takes 32x32 grey patches and returns L2-normalised descriptors:

Shape:
    - Input: (B, 1, 32, 32) float, any intensity scale (each net normalises on entry)
    - Output: (B, D) float, unit L2 norm

Architectures:
    - :class:`HyNet` (Tian et al. 2020): FRN + TLU after every conv but the last, conv biases,
      dropout, an 8x8 last conv, BatchNorm without affine, L2 norm. The teacher is ``HyNet(128)``.
    - :class:`L2NetBody` for HardNet (Mishchuk et al. 2017) and SOSNet (Tian et al. 2019):
      the L2-Net layout, BatchNorm without affine, ReLU, no biases.
    - :class:`StudentNet`: the distilled student, 6 layers: a standard 3x3 conv, four depthwise
      separable convs (depthwise 3x3, pointwise 1x1, MobileNet style) and a standard last conv.
    - :class:`TFeat`, :class:`HardTFeat`: published 128-D networks, only for converted weights
      trained on the real UBC patches (TFeat's output is not L2-normalised).

Changing ``descriptor_dims`` changes only the last conv (the paper's fair 64-D comparison).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from descriptors.errors import DescriptorError

PATCH_PX = 32


def check_patches(patches: torch.Tensor, patch_px: int = PATCH_PX) -> None:
    if patches.ndim != 4 or patches.shape[1] != 1 or patches.shape[2:] != (patch_px, patch_px):
        raise DescriptorError(
            f"patches must have shape (B, 1, {patch_px}, {patch_px}), got {tuple(patches.shape)}"
        )


def normalise_patches(x: torch.Tensor, eps: float = 1e-7) -> torch.Tensor:
    """Per-patch zero mean, unit standard deviation (HardNet's input normalisation)."""
    flat = x.reshape(x.shape[0], -1)
    mean = flat.mean(dim=1).reshape(-1, 1, 1, 1)
    std = flat.std(dim=1).reshape(-1, 1, 1, 1)
    return (x - mean) / (std + eps)


class FRN(nn.Module):
    """Filter Response Normalisation (Singh & Krishnan 2020): x / sqrt(mean(x^2) + eps), affine."""

    def __init__(self, channels: int, eps: float = 1e-6) -> None:
        super().__init__()
        self.eps = eps
        self.weight = nn.Parameter(torch.ones(1, channels, 1, 1))
        self.bias = nn.Parameter(torch.zeros(1, channels, 1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        nu2 = x.pow(2).mean(dim=(2, 3), keepdim=True)
        return self.weight * x * torch.rsqrt(nu2 + self.eps) + self.bias


class TLU(nn.Module):
    """Thresholded Linear Unit: max(x, tau) with a learned per-channel tau."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.tau = nn.Parameter(torch.zeros(1, channels, 1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.max(x, self.tau)


class PatchDescriptorNet(nn.Module):
    """Common entry check and output normalisation; subclasses define ``features``."""

    patch_px: int = PATCH_PX
    descriptor_dims: int = 128
    normalise_output: bool = True

    def features_of(self, x: torch.Tensor) -> torch.Tensor:
        """Raw (B, D, ...) output for (B, 1, P, P) float patches."""
        raise NotImplementedError

    def forward(self, patches: torch.Tensor) -> torch.Tensor:
        check_patches(patches, self.patch_px)
        raw = self.features_of(patches.float()).reshape(patches.shape[0], -1)
        return F.normalize(raw, p=2.0, dim=1) if self.normalise_output else raw


_L2NET_CHANNELS = ((1, 32, 1), (32, 32, 1), (32, 64, 2), (64, 64, 1), (64, 128, 2), (128, 128, 1))


class HyNet(PatchDescriptorNet):
    """HyNet: 7 convs, FRN + TLU after the input and after every conv but the last."""

    def __init__(self, descriptor_dims: int = 128, drop_rate: float = 0.3) -> None:
        super().__init__()
        self.descriptor_dims = descriptor_dims
        layers: list[nn.Module] = [FRN(1), TLU(1)]
        for c_in, c_out, stride in _L2NET_CHANNELS:
            layers += [nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=True), FRN(c_out), TLU(c_out)]
        layers += [
            nn.Dropout(drop_rate),
            nn.Conv2d(128, descriptor_dims, 8, bias=False),
            nn.BatchNorm2d(descriptor_dims, affine=False),
        ]
        self.body = nn.Sequential(*layers)

    def features_of(self, x):
        return self.body(x / 255.0)


class L2NetBody(PatchDescriptorNet):
    """The L2-Net layout used by HardNet and SOSNet: conv-BN-ReLU x6, dropout, 8x8 conv, BN."""

    def __init__(self, descriptor_dims: int = 128, drop_rate: float = 0.3) -> None:
        super().__init__()
        self.descriptor_dims = descriptor_dims
        layers: list[nn.Module] = []
        for c_in, c_out, stride in _L2NET_CHANNELS:
            layers += [
                nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False),
                nn.BatchNorm2d(c_out, affine=False),
                nn.ReLU(inplace=True),
            ]
        layers += [
            nn.Dropout(drop_rate),
            nn.Conv2d(128, descriptor_dims, 8, bias=False),
            nn.BatchNorm2d(descriptor_dims, affine=False),
        ]
        self.body = nn.Sequential(*layers)

    def features_of(self, x):
        return self.body(normalise_patches(x))


class HardNet(L2NetBody):
    """HardNet: the L2-Net body trained with the hardest-in-batch triplet loss."""


class SOSNet(L2NetBody):
    """SOSNet: the L2-Net body trained with first- and second-order similarity losses."""


def _conv_bn_relu(c_in: int, c_out: int, kernel: int, stride: int, groups: int = 1) -> list[nn.Module]:
    return [
        nn.Conv2d(c_in, c_out, kernel, stride=stride, padding=kernel // 2, groups=groups, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    ]


def depthwise_separable(c_in: int, c_out: int, stride: int) -> nn.Sequential:
    """MobileNet block: depthwise 3x3 conv (BN, ReLU) then pointwise 1x1 conv (BN, ReLU)."""
    return nn.Sequential(
        *_conv_bn_relu(c_in, c_in, 3, stride, groups=c_in), *_conv_bn_relu(c_in, c_out, 1, 1)
    )


class StudentNet(PatchDescriptorNet):
    """The compact student: conv 3x3 -> 4 depthwise-separable convs -> last conv, 64-D.

    Strides are placed early (32 -> 16 -> 8 -> 4 px maps) so that one CPU thread describes a
    frame's ~650 patches in a few tens of milliseconds; BatchNorm folds into the convs.
    """

    def __init__(self, descriptor_dims: int = 64) -> None:
        super().__init__()
        self.descriptor_dims = descriptor_dims
        self.body = nn.Sequential(
            *_conv_bn_relu(1, 32, 3, 2),  # 16x16
            depthwise_separable(32, 64, 2),  # 8x8
            depthwise_separable(64, 64, 1),
            depthwise_separable(64, 128, 1),
            depthwise_separable(128, 128, 2),  # 4x4
            nn.Conv2d(128, descriptor_dims, 4, bias=False),
            nn.BatchNorm2d(descriptor_dims, affine=False),
        )

    def features_of(self, x):
        return self.body(normalise_patches(x))


class _FixedWidth(PatchDescriptorNet):
    """A published network whose output width cannot change (converted external weights)."""

    descriptor_dims = 128

    def __init__(self, descriptor_dims: int = 128) -> None:
        super().__init__()
        if int(descriptor_dims) != type(self).descriptor_dims:
            raise DescriptorError(
                f"{type(self).__name__} is {type(self).descriptor_dims}-D only, got descriptor_dims={descriptor_dims}"
            )


class TFeat(_FixedWidth):
    """TFeat (Balntas et al. 2016): instance norm, conv 7x7 (32), tanh, max-pool, conv 6x6 (64),
    tanh, linear 128, tanh. Raw (not L2-normalised) output, as it was trained."""

    normalise_output = False

    def __init__(self, descriptor_dims: int = 128) -> None:
        super().__init__(descriptor_dims)
        self.features = nn.Sequential(
            nn.InstanceNorm2d(1, affine=False),
            nn.Conv2d(1, 32, kernel_size=7),
            nn.Tanh(),
            nn.MaxPool2d(kernel_size=2, stride=2),
            nn.Conv2d(32, 64, kernel_size=6),
            nn.Tanh(),
        )
        self.descr = nn.Sequential(nn.Linear(64 * 8 * 8, 128), nn.Tanh())

    def features_of(self, x: torch.Tensor) -> torch.Tensor:
        return self.descr(self.features(x / 255.0).reshape(x.shape[0], -1))


class HardTFeat(_FixedWidth):
    """The TFeat layout trained with the HardNet loss (Mishkin et al., affnet): per-patch
    standardisation, conv 7x7 (32), tanh, max-pool, conv 6x6 (64), tanh, dropout, conv 8x8 (128),
    tanh, L2 norm."""

    def __init__(self, descriptor_dims: int = 128) -> None:
        super().__init__(descriptor_dims)
        self.features = nn.Sequential(
            nn.Conv2d(1, 32, kernel_size=7),
            nn.Tanh(),
            nn.MaxPool2d(kernel_size=2, stride=2),
            nn.Conv2d(32, 64, kernel_size=6),
            nn.Tanh(),
        )
        self.classifier = nn.Sequential(nn.Dropout(0.1), nn.Conv2d(64, 128, kernel_size=8), nn.Tanh())

    def features_of(self, x: torch.Tensor) -> torch.Tensor:
        return self.classifier(self.features(normalise_patches(x)))


ARCHITECTURES: dict[str, type[PatchDescriptorNet]] = {
    "hynet": HyNet,
    "hardnet": HardNet,
    "sosnet": SOSNet,
    "student": StudentNet,
    "tfeat": TFeat,
    "hardtfeat": HardTFeat,
}


def build_net(arch: str, descriptor_dims: int) -> PatchDescriptorNet:
    from descriptors.errors import did_you_mean

    if arch not in ARCHITECTURES:
        raise DescriptorError(
            f"unknown architecture '{arch}'{did_you_mean(arch, ARCHITECTURES)}; "
            f"known: {', '.join(sorted(ARCHITECTURES))}"
        )
    return ARCHITECTURES[arch](descriptor_dims=descriptor_dims)


def count_parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())
