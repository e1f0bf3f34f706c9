"""Training loop of the CNN descriptors: resumable checkpoints, a progress bar, a weights file
and a model card at the end. Runs on the CPU with an explicit thread count."""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from descriptors.config import TrainConfig, config_fingerprint
from descriptors.errors import DescriptorError
from descriptors.patchdata import (
    PatchPairs,
    concat_pairs,
    make_patch_pairs,
    make_validation_pairs,
    unique_point_batches,
)
from descriptors.weights import WEIGHTS_DIR, WeightsInfo, atomic_torch_save, save_weights, weights_path


@dataclass(frozen=True)
class TrainResult:
    name: str
    weights_file: Path
    steps: int
    wall_s: float
    params: int
    train_pairs: int
    final_loss: float
    validation: dict  # fpr95 / map on held-out pairs, real-valued and (if binary) sign codes


def _save_npz(path: Path, **arrays) -> None:
    """``np.savez`` through a temp file of its own (runs sharing a data folder never collide)."""
    from descriptors.atomic import atomic_path

    with atomic_path(path, suffix=".npz") as tmp, open(tmp, "wb") as f:
        np.savez(f, **arrays)


def _cached_pairs(path: Path, key: str, make: Callable[[], PatchPairs]) -> PatchPairs:
    if path.is_file():
        with np.load(path) as z:
            if str(z["key"]) == key:
                return PatchPairs(z["anchors"], z["positives"], z["point_ids"])
    pairs = make()
    _save_npz(path, key=key, anchors=pairs.anchors, positives=pairs.positives, point_ids=pairs.point_ids)
    return pairs


def pairs_digest(pairs: PatchPairs) -> str:
    """A content digest of a pair set (16 hex digits of SHA-256)."""
    import hashlib

    h = hashlib.sha256()
    for array in (pairs.anchors, pairs.positives, pairs.point_ids):
        h.update(np.ascontiguousarray(array).tobytes())
    return h.hexdigest()[:16]


def training_pairs(cfg: TrainConfig, data_dir: Path, extra_pairs: PatchPairs | None = None):
    """``(training pairs, validation pairs, data key)`` of ``cfg``, cached in ``data_dir``; the
    key names the generated data and, when given, the extra (synthetic world) pairs' digest."""
    data_seed = cfg.patch_data_seed
    data_key = json.dumps([dataclasses.asdict(cfg.data), data_seed], sort_keys=True)
    pairs = _cached_pairs(data_dir / "train_pairs.npz", data_key, lambda: make_patch_pairs(cfg.data, data_seed))
    validation = _cached_pairs(
        data_dir / "val_pairs.npz", data_key, lambda: make_validation_pairs(cfg.data, data_seed)
    )
    if extra_pairs is not None and len(extra_pairs):
        pairs = concat_pairs([pairs, extra_pairs])
        data_key = json.dumps([data_key, pairs_digest(extra_pairs)])
    return pairs, validation, data_key


def _lr_factor(cfg: TrainConfig, step: int) -> float:
    progress = step / max(cfg.steps, 1)
    if cfg.lr_schedule == "linear":
        return max(1.0 - progress, 0.0)
    if cfg.lr_schedule == "cosine":
        return 0.5 * (1.0 + math.cos(math.pi * progress))
    return 1.0


def _epoch_batches(cfg: TrainConfig, point_ids: np.ndarray, epoch: int) -> list[np.ndarray]:
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, epoch]))
    return list(unique_point_batches(point_ids, cfg.batch_size, rng))


def pair_metrics(desc_a: np.ndarray, desc_p: np.ndarray, *, binary: bool, seed: int = 0) -> dict:
    """FPR95 (percent), mAP and matching accuracy of aligned descriptor rows (row i <-> row i).

    Verification uses one random non-matching pair per matching pair (HPatches' balanced lists).
    """
    from descriptors.evaluate import balanced_negatives, verification_metrics

    return verification_metrics(desc_a, desc_p, balanced_negatives(len(desc_a), seed), binary=binary)


def validate(net, pairs: PatchPairs, *, binary: bool, threads: int, max_pairs: int = 2000) -> dict:
    from descriptors.cnn import describe_patches, pack_signs

    sub = pairs.subset(np.arange(min(len(pairs), max_pairs)))
    a = describe_patches(net, sub.anchors, threads=threads)
    p = describe_patches(net, sub.positives, threads=threads)
    result = {f"real_{k}": v for k, v in pair_metrics(a, p, binary=False).items()}
    if binary:
        result.update({f"bin_{k}": v for k, v in pair_metrics(pack_signs(a), pack_signs(p), binary=True).items()})
    return result


def load_teacher(cfg: TrainConfig, weights_dir: Path = WEIGHTS_DIR):
    """The distillation teacher of ``cfg``: ``(net, WeightsInfo, file)``. A missing file, or a
    teacher that reads another patch size or support than the student's data, is a
    :class:`DescriptorError` naming the file and what was expected."""
    from descriptors.weights import load_weights

    teacher_file = weights_path(cfg.teacher, weights_dir)
    if not teacher_file.is_file() and weights_path(cfg.teacher, WEIGHTS_DIR).is_file():
        teacher_file = weights_path(cfg.teacher, WEIGHTS_DIR)  # a shipped teacher, output elsewhere
    expected = f"a descriptors weights file of a teacher reading {cfg.data.patch_px}x{cfg.data.patch_px} patches " \
               f"from a {cfg.data.support_px:g} px support"
    if not teacher_file.is_file():
        raise DescriptorError(f"train config: teacher weights file not found: {teacher_file}; expected {expected}")
    net, info = load_weights(teacher_file)
    if int(net.patch_px) != cfg.data.patch_px or float(info.support_px) != float(cfg.data.support_px):
        raise DescriptorError(
            f"train config: teacher {teacher_file} reads {net.patch_px}x{net.patch_px} patches from a "
            f"{info.support_px:g} px support; expected {expected}"
        )
    return net, info, teacher_file


def _teacher_codes(teacher, teacher_file: Path, pairs: PatchPairs, cache_dir: Path, data_key: str, threads: int, log):
    """The teacher's descriptors of every training pair, L2-normalised (TFeat's raw tanh output
    has another distance scale than the unit-norm student; lambda_r = 0.95 assumes unit norms),
    cached in ``cache_dir`` per teacher file and data."""
    import hashlib

    import torch

    from descriptors.cnn import describe_patches
    from descriptors.inference import fold_batchnorm, fuse_frn_tlu

    teacher = fuse_frn_tlu(fold_batchnorm(teacher))  # same outputs, 2-3x faster
    digest = hashlib.sha256(teacher_file.read_bytes()).hexdigest()[:16]
    path = cache_dir / f"teacher_codes_{digest}.npz"
    key = json.dumps([data_key, digest, len(pairs)])
    if path.is_file():
        with np.load(path) as z:
            if str(z["key"]) == key:
                return torch.from_numpy(z["a"]), torch.from_numpy(z["p"])
    log(f"describing the training pairs with teacher {teacher_file.name}")
    codes = []
    for patches in (pairs.anchors, pairs.positives):
        d = describe_patches(teacher, patches, threads=threads)
        codes.append(d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12))
    _save_npz(path, key=key, a=codes[0], p=codes[1])
    return torch.from_numpy(codes[0]), torch.from_numpy(codes[1])


def centred_codes(a, p):
    """Teacher codes minus their mean over all training patches, L2-normalised again. A teacher
    whose codes fill a narrow cone (HardTFeat: the mean code has norm 0.85, some bits never
    change) then has unit-norm distances and balanced bits, like the student's zero-mean outputs."""
    import torch

    mean = torch.cat([a, p]).mean(dim=0, keepdim=True)
    return tuple(torch.nn.functional.normalize(x - mean, dim=1) for x in (a, p))


def train(
    cfg: TrainConfig,
    *,
    work_dir: Path,
    weights_dir: Path = WEIGHTS_DIR,
    extra_pairs: PatchPairs | None = None,
    progress: bool = True,
    log: Callable[[str], None] = print,
    data_dir: Path | None = None,
) -> TrainResult:
    """Train ``cfg`` (resuming from ``work_dir/checkpoint.pt`` when it matches) and write
    ``weights_dir/<name>.pt`` and its model card ``<name>.md``. The patch pairs and the teacher's
    codes are cached in ``data_dir`` (default ``work_dir``), which runs on the same data share."""
    import torch

    from descriptors.losses import training_loss
    from descriptors.nets import build_net, count_parameters

    torch.set_num_threads(cfg.threads)
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    data_dir = Path(data_dir) if data_dir is not None else work_dir
    data_dir.mkdir(parents=True, exist_ok=True)
    fingerprint = config_fingerprint(cfg)
    pairs, validation, data_key = training_pairs(cfg, data_dir, extra_pairs)
    if len(pairs) < cfg.batch_size:
        raise DescriptorError(f"only {len(pairs)} training pairs, fewer than batch_size {cfg.batch_size}")
    log(f"{cfg.name}: {len(pairs)} training pairs, {len(validation)} validation pairs")

    teacher_codes = None
    teacher_name = None
    if cfg.loss == "distill":
        teacher, teacher_info, teacher_file = load_teacher(cfg, weights_dir)
        teacher_name = teacher_info.name
        teacher_codes = _teacher_codes(teacher, teacher_file, pairs, data_dir, data_key, cfg.threads, log)
        if cfg.teacher_centre:
            teacher_codes = centred_codes(*teacher_codes)

    net = build_net(cfg.arch, cfg.descriptor_dims)
    optimiser = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimiser, lambda s: _lr_factor(cfg, s))
    step, wall_before = 0, 0.0
    checkpoint = work_dir / "checkpoint.pt"
    if checkpoint.is_file():
        state = torch.load(checkpoint, map_location="cpu", weights_only=True)
        if state.get("fingerprint") == fingerprint:
            net.load_state_dict(state["model"])
            optimiser.load_state_dict(state["optimiser"])
            scheduler.load_state_dict(state["scheduler"])
            step, wall_before = int(state["step"]), float(state["wall_s"])
            log(f"{cfg.name}: resuming at step {step}")
        else:
            log(f"{cfg.name}: checkpoint is for another config, starting afresh")

    def save_checkpoint(at_step: int) -> None:
        atomic_torch_save(
            {
                "fingerprint": fingerprint, "step": at_step, "wall_s": wall_before + time.perf_counter() - t0,
                "model": net.state_dict(), "optimiser": optimiser.state_dict(),
                "scheduler": scheduler.state_dict(),
            },
            checkpoint,
        )

    from tqdm import tqdm

    t0 = time.perf_counter()
    net.train()
    anchors = torch.from_numpy(pairs.anchors)
    positives = torch.from_numpy(pairs.positives)
    epoch_batches: dict[int, list[np.ndarray]] = {}
    per_epoch = len(_epoch_batches(cfg, pairs.point_ids, 0))
    if per_epoch == 0:
        raise DescriptorError(f"no batch of {cfg.batch_size} distinct points fits the training data")
    last_loss = float("nan")
    bar = tqdm(total=cfg.steps, initial=step, desc=cfg.name, disable=not progress, unit="step")
    while step < cfg.steps:
        epoch, offset = divmod(step, per_epoch)
        if epoch not in epoch_batches:
            epoch_batches = {epoch: _epoch_batches(cfg, pairs.point_ids, epoch)}
        index = torch.from_numpy(epoch_batches[epoch][offset])
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed * 1_000_003 + step)  # dropout: reproducible on resume
            batch = torch.cat([anchors[index], positives[index]]).unsqueeze(1).float()
            out = net(batch)
        desc_a, desc_p = out[: len(index)], out[len(index) :]
        teacher_a = teacher_p = None
        if teacher_codes is not None:
            teacher_a, teacher_p = teacher_codes[0][index], teacher_codes[1][index]
        terms = training_loss(cfg.loss, desc_a, desc_p, cfg.loss_weights, teacher_a, teacher_p)
        optimiser.zero_grad(set_to_none=True)
        terms["total"].backward()
        optimiser.step()
        scheduler.step()
        step += 1
        last_loss = float(terms["total"].detach())
        bar.update(1)
        bar.set_postfix({k: f"{float(v.detach()):.3f}" for k, v in terms.items()})
        if step % cfg.checkpoint_every == 0 or step == cfg.steps:
            save_checkpoint(step)
    bar.close()
    wall_s = wall_before + time.perf_counter() - t0

    net.eval()
    metrics = validate(net, validation, binary=cfg.binary, threads=cfg.threads)
    params = count_parameters(net)
    meta = {
        "config": dataclasses.asdict(cfg), "steps": step, "wall_s": round(wall_s, 1),
        "threads": cfg.threads, "params": params, "train_pairs": len(pairs),
        "train_points": int(np.unique(pairs.point_ids).size),
        "synthetic_world_pairs": 0 if extra_pairs is None else len(extra_pairs),
        "teacher": teacher_name, "validation": metrics, "binary": cfg.binary, "summary": cfg.summary,
    }
    out_file = weights_dir / f"{cfg.name}.pt"
    save_weights(out_file, net, WeightsInfo(cfg.name, cfg.arch, cfg.descriptor_dims, cfg.data.support_px, meta))
    write_model_card(weights_dir / f"{cfg.name}.md", meta)
    log(f"{cfg.name}: wrote {out_file} after {step} steps in {wall_s:.0f} s; validation {metrics}")
    return TrainResult(cfg.name, out_file, step, wall_s, params, len(pairs), last_loss, metrics)


def export_snapshot(cfg: TrainConfig, *, work_dir: Path, weights_dir: Path = WEIGHTS_DIR) -> Path:
    """Write ``weights_dir/<name>.pt`` (and its card) from the last checkpoint of a run still in
    progress, so that a long training can be evaluated before it ends; training is not touched."""
    import torch

    from descriptors.nets import build_net, count_parameters

    checkpoint = Path(work_dir) / "checkpoint.pt"
    if not checkpoint.is_file():
        raise DescriptorError(f"no checkpoint to export: {checkpoint} not found (train with this --work-dir first)")
    state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    if state.get("fingerprint") != config_fingerprint(cfg):
        raise DescriptorError(f"checkpoint {checkpoint} belongs to another config than {cfg.name}")
    net = build_net(cfg.arch, cfg.descriptor_dims)
    net.load_state_dict(state["model"])
    net.eval()
    pairs_file = Path(work_dir) / "train_pairs.npz"
    n_pairs = n_points = 0
    if pairs_file.is_file():
        with np.load(pairs_file) as z:
            n_pairs, n_points = int(z["point_ids"].size), int(np.unique(z["point_ids"]).size)
    summary = f"{cfg.summary} Snapshot at step {int(state['step'])} of {cfg.steps}."
    meta = {
        "config": dataclasses.asdict(dataclasses.replace(cfg, summary=summary)), "steps": int(state["step"]),
        "wall_s": round(float(state["wall_s"]), 1), "threads": cfg.threads, "params": count_parameters(net),
        "train_pairs": n_pairs, "train_points": n_points, "synthetic_world_pairs": 0, "teacher": None,
        "validation": {}, "binary": cfg.binary, "summary": summary,
    }
    out = Path(weights_dir) / f"{cfg.name}.pt"
    save_weights(out, net, WeightsInfo(cfg.name, cfg.arch, cfg.descriptor_dims, cfg.data.support_px, meta))
    write_model_card(out.with_suffix(".md"), meta)
    return out


def write_model_card(path: Path, meta: dict, evaluation_rows: list[dict] | None = None) -> None:
    """A short Markdown card: what the model is, what it was trained on, how long, how well."""
    cfg = meta["config"]
    data = cfg["data"]
    lines = [
        f"# {cfg['name']}",
        "",
        cfg.get("summary") or "",
        "",
        f"- architecture: `{cfg['arch']}`, {cfg['descriptor_dims']}-D"
        + (f", binarised to {cfg['descriptor_dims']} bits" if meta["binary"] else ", float32")
        + f"; {meta['params']:,} parameters",
        f"- loss: `{cfg['loss']}`" + (f", teacher `{meta['teacher']}`" if meta.get("teacher") else "")
        + f"; weights {cfg['loss_weights']}",
        f"- data: {meta['train_pairs']:,} patch pairs of {meta['train_points']:,} surface points: "
        f"{len(data['images'])} bundled sample photographs ({', '.join(data['images'])}) x "
        f"{data['views_per_image']} random homographic/photometric "
        f"views, {data['textures']} procedural textures; {meta['synthetic_world_pairs']:,} multi-view pairs from "
        f"the synthetic world; corners from `detect_corners`, support {data['support_px']} px -> "
        f"{data['patch_px']} px patches; rotation augmentation p={data['pair_rotation_prob']}. "
        "No HPatches/Oxford data.",
        f"- training: {meta['steps']} steps, batch {cfg['batch_size']}, Adam lr {cfg['lr']} "
        f"({cfg['lr_schedule']} schedule), seed {cfg['seed']}, data seed {cfg.get('data_seed') if cfg.get('data_seed') is not None else cfg['seed']}, {meta['threads']} CPU thread(s), "
        f"wall time {meta['wall_s']:.0f} s",
        "- held-out validation pairs (scikit-image coffee, rocket): "
        + ", ".join(f"{k} {v:.3f}" for k, v in meta["validation"].items()),
    ]
    if evaluation_rows:
        lines += ["", "## Evaluation", "", "| data | bits | FPR95 % | mAP | match acc |", "|---|---|---|---|---|"]
        lines += [
            f"| {r['data']} | {r['bits']} | {r['fpr95']:.2f} | {r['map']:.3f} | {r['match_acc']:.3f} |"
            for r in evaluation_rows
        ]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)


def refresh_model_card(weights_file: Path, evaluation_rows: list[dict]) -> Path:
    """Rewrite ``<name>.md`` beside a weights file with evaluation rows
    (``{data, bits, fpr95, map, match_acc}`` each)."""
    import torch

    weights_file = Path(weights_file)
    blob = torch.load(weights_file, map_location="cpu", weights_only=True)
    card = weights_file.with_suffix(".md")
    write_model_card(card, blob["meta"], evaluation_rows)
    return card
