"""Training configurations: YAML validated into frozen dataclasses (unknown keys rejected)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from descriptors.errors import DescriptorError, did_you_mean
from descriptors.losses import LossWeights
from descriptors.nets import ARCHITECTURES
from descriptors.patchdata import PatchDataConfig

LOSS_KINDS = ("triplet", "sos", "hynet", "basic", "distill")
LR_SCHEDULES = ("linear", "cosine", "constant")
CONFIG_DIR = Path(__file__).resolve().parent / "configs"


@dataclass(frozen=True)
class TrainConfig:
    name: str  # the weights file and registered descriptor name
    arch: str  # hynet | hardnet | sosnet | student
    descriptor_dims: int
    loss: str  # triplet | sos | hynet | basic | distill
    teacher: str | None = None  # weights name or path, for loss: distill
    binary: bool = False  # registered as a packed sign code (Hamming) rather than float32
    steps: int = 1000
    batch_size: int = 128
    lr: float = 0.01  # Adam, as in the paper
    lr_schedule: str = "linear"  # linear decay to zero, cosine, or constant
    weight_decay: float = 1e-4
    seed: int = 0  # initialisation, batch order, dropout
    data_seed: int | None = None  # patch data (default: seed); equal across models for fairness
    threads: int = 1
    checkpoint_every: int = 100
    synthetic_world_pairs: int = 0  # multi-view pairs from mrsim's synthetic world (via the CLI)
    teacher_centre: bool = False  # distill from teacher codes minus their training-set mean, renormalised
    summary: str = ""
    loss_weights: LossWeights = field(default_factory=LossWeights)
    data: PatchDataConfig = field(default_factory=PatchDataConfig)

    def __post_init__(self) -> None:
        def bad(key, value, allowed):
            raise DescriptorError(f"train config: {key} = {value!r} is not allowed; {allowed}")

        if self.arch not in ARCHITECTURES:
            bad("arch", self.arch, f"one of {', '.join(sorted(ARCHITECTURES))}{did_you_mean(self.arch, ARCHITECTURES)}")
        if self.loss not in LOSS_KINDS:
            bad("loss", self.loss, f"one of {', '.join(LOSS_KINDS)}{did_you_mean(self.loss, LOSS_KINDS)}")
        if self.lr_schedule not in LR_SCHEDULES:
            bad("lr_schedule", self.lr_schedule, f"one of {', '.join(LR_SCHEDULES)}")
        if self.loss == "distill" and not self.teacher:
            bad("teacher", self.teacher, "loss: distill needs a teacher weights name")
        for key in ("descriptor_dims", "steps", "batch_size", "threads", "checkpoint_every"):
            if int(getattr(self, key)) < (2 if key == "batch_size" else 1):
                bad(key, getattr(self, key), "must be a positive integer (batch_size >= 2)")
        if self.binary and self.descriptor_dims % 8:
            bad("descriptor_dims", self.descriptor_dims, "binary codes need a multiple of 8")
        if not self.lr > 0:
            bad("lr", self.lr, "must be > 0")

    @property
    def patch_data_seed(self) -> int:
        return self.seed if self.data_seed is None else int(self.data_seed)

    def quick(self) -> TrainConfig:
        """A tiny version for tests and smoke runs: seconds, not minutes."""
        data = dataclasses.replace(
            self.data, images=("camera",), textures=1, views_per_image=2, corners_per_image=60,
            texture_size_px=160,
        )
        return dataclasses.replace(
            self, steps=3, batch_size=16, checkpoint_every=2, data=data,
            synthetic_world_pairs=0,  # rendering the world takes tens of seconds
        )


def _build(cls, values: dict, where: str):
    if not isinstance(values, dict):
        raise DescriptorError(f"train config: {where or 'top level'} must be a mapping, got {type(values).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in values:
        if key not in fields:
            raise DescriptorError(
                f"train config: unknown key '{where}{key}'{did_you_mean(key, fields)}; "
                f"allowed: {', '.join(sorted(fields))}"
            )
    kwargs = dict(values)
    if cls is TrainConfig:
        if "loss_weights" in kwargs:
            kwargs["loss_weights"] = _build(LossWeights, kwargs["loss_weights"], "loss_weights.")
        if "data" in kwargs:
            kwargs["data"] = _build(PatchDataConfig, kwargs["data"], "data.")
    if cls is PatchDataConfig and "images" in kwargs:
        kwargs["images"] = tuple(kwargs["images"])
    missing = [n for n, f in fields.items() if f.default is dataclasses.MISSING
               and f.default_factory is dataclasses.MISSING and n not in kwargs]
    if missing:
        raise DescriptorError(f"train config: missing key '{where}{missing[0]}'")
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise DescriptorError(f"train config: {exc}") from None


def load_train_config(path: str | Path) -> TrainConfig:
    import yaml

    path = Path(path)
    if not path.is_file():
        raise DescriptorError(f"train config not found: {path}")
    try:
        values = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise DescriptorError(f"train config {path} is not valid YAML: {str(exc).splitlines()[0]}") from None
    return _build(TrainConfig, values, "")


def config_fingerprint(cfg: TrainConfig) -> str:
    """Stable hash of everything that shapes the result (checkpoints only resume on a match)."""
    import hashlib
    import json

    values = dataclasses.asdict(cfg)
    # options added after checkpoints existed stay out of the hash at their defaults (resumable)
    if not values["teacher_centre"]:
        del values["teacher_centre"]
    if values["loss_weights"]["bin_soft_sign_eps"] == LossWeights().bin_soft_sign_eps:
        del values["loss_weights"]["bin_soft_sign_eps"]
    text = json.dumps(values, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
