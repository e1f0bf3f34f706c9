"""Inference helpers: fold BatchNorm into the preceding convs, fuse FRN + TLU into one pass, run
with a bounded thread count. Each transform returns an eval-mode copy with unchanged outputs."""

from __future__ import annotations

import contextlib
import copy

import torch
from torch import nn


def fold_batchnorm(net: nn.Module) -> nn.Module:
    """A copy of ``net`` (in eval mode) with every Conv2d -> BatchNorm2d pair inside an
    ``nn.Sequential`` merged into one biased Conv2d; the outputs are unchanged."""
    return _replace_pairs(net, nn.Conv2d, nn.BatchNorm2d, _merged)


def _replace_pairs(net: nn.Module, first: type, second: type, make) -> nn.Module:
    """A copy of ``net`` in eval mode where each ``first`` module directly followed by a
    ``second`` inside an ``nn.Sequential`` becomes ``make(a, b)`` followed by an Identity."""
    net = copy.deepcopy(net).eval()
    for module in net.modules():
        if not isinstance(module, nn.Sequential):
            continue
        children = list(module.children())
        for i in range(len(children) - 1):
            a, b = children[i], children[i + 1]
            if isinstance(a, first) and isinstance(b, second):
                module[i] = make(a, b)
                module[i + 1] = nn.Identity()
    return net


@torch.no_grad()
def _merged(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> nn.Conv2d:
    scale = torch.rsqrt(bn.running_var + bn.eps)
    if bn.affine:
        scale = scale * bn.weight
    shift = -bn.running_mean * scale
    if bn.affine:
        shift = shift + bn.bias
    bias = conv.bias if conv.bias is not None else torch.zeros_like(bn.running_mean)
    merged = nn.Conv2d(
        conv.in_channels, conv.out_channels, conv.kernel_size, stride=conv.stride,
        padding=conv.padding, dilation=conv.dilation, groups=conv.groups, bias=True,
    )
    merged.weight.copy_(conv.weight * scale.reshape(-1, 1, 1, 1))
    merged.bias.copy_(bias * scale + shift)
    return merged


class FrnTlu(nn.Module):
    """FRN followed by TLU, for inference: max(w * x / sqrt(mean(x^2) + eps) + b, tau).

    The training modules take six full passes over the activations (square, mean, three
    elementwise products and sums, max); this takes three (a norm, one fused multiply-add, an
    in-place clamp), which makes HyNet-style networks ~2x cheaper on a CPU."""

    def __init__(self, frn: nn.Module, tlu: nn.Module) -> None:
        super().__init__()
        self.eps = float(frn.eps)
        self.register_buffer("weight", frn.weight.detach().clone())
        self.register_buffer("bias", frn.bias.detach().clone())
        self.register_buffer("tau", tlu.tau.detach().clone())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        area = x.shape[2] * x.shape[3]
        nu2 = torch.linalg.vector_norm(x, 2, dim=(2, 3), keepdim=True).square() / area
        y = torch.addcmul(self.bias, x, self.weight * torch.rsqrt(nu2 + self.eps))
        return y.clamp_min_(self.tau)


def fuse_frn_tlu(net: nn.Module) -> nn.Module:
    """A copy of ``net`` (in eval mode) with every FRN -> TLU pair inside an ``nn.Sequential``
    replaced by one :class:`FrnTlu`; the outputs are unchanged (to float rounding)."""
    from descriptors.nets import FRN, TLU

    return _replace_pairs(net, FRN, TLU, FrnTlu)


@contextlib.contextmanager
def torch_threads(threads: int):
    """Run a block with ``threads`` intra-op threads, restoring the previous count after."""
    previous = torch.get_num_threads()
    if previous != threads:
        torch.set_num_threads(threads)
    try:
        yield
    finally:
        if previous != threads:
            torch.set_num_threads(previous)
