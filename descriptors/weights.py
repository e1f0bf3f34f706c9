"""Weights files of the CNN descriptors: one torch file per model, always loaded with
``weights_only=True``; a missing or corrupt file is a :class:`DescriptorError` naming it."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from descriptors.atomic import atomic_path
from descriptors.errors import DescriptorError

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
FORMAT = "descriptors-weights"
VERSION = 1


@dataclass(frozen=True)
class WeightsInfo:
    name: str
    arch: str
    descriptor_dims: int
    support_px: float
    meta: dict


def weights_path(name_or_path: str | os.PathLike, weights_dir: Path | None = None) -> Path:
    """A model name (``student64``) maps to ``<weights_dir>/<name>.pt``; a path stays a path."""
    text = str(name_or_path)
    if text.endswith(".pt") or os.sep in text:
        return Path(text)
    return (weights_dir or WEIGHTS_DIR) / f"{text}.pt"


def atomic_torch_save(obj, path: Path) -> None:
    import torch

    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


def save_weights(path: Path, net, info: WeightsInfo) -> None:
    state = {k: v.detach().cpu().clone() for k, v in net.state_dict().items()}
    atomic_torch_save(
        {
            "format": FORMAT,
            "version": VERSION,
            "name": info.name,
            "arch": info.arch,
            "descriptor_dims": int(info.descriptor_dims),
            "support_px": float(info.support_px),
            "meta": info.meta,
            "state_dict": state,
        },
        path,
    )


def load_weights(path: Path):
    """Build the network stored in ``path``; returns ``(net in eval mode, WeightsInfo)``."""
    import torch

    from descriptors.nets import build_net

    path = Path(path)
    if not path.is_file():
        raise DescriptorError(f"weights file not found: {path}")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # any unpickling failure means a corrupt or foreign file
        raise DescriptorError(f"weights file {path} is corrupt or not a torch file ({type(exc).__name__})") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise DescriptorError(f"weights file {path} is not a descriptors weights file")
    if blob.get("version") != VERSION:
        raise DescriptorError(f"weights file {path} has version {blob.get('version')}, expected {VERSION}")
    info = WeightsInfo(
        name=str(blob["name"]), arch=str(blob["arch"]), descriptor_dims=int(blob["descriptor_dims"]),
        support_px=float(blob["support_px"]), meta=dict(blob.get("meta", {})),
    )
    net = build_net(info.arch, info.descriptor_dims)
    try:
        net.load_state_dict(blob["state_dict"])
    except (RuntimeError, KeyError) as exc:
        raise DescriptorError(f"weights file {path} does not fit architecture '{info.arch}': {str(exc).splitlines()[0]}") from None
    return net.eval(), info
