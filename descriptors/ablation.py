"""The distillation ablation: the same student, data, steps, optimiser and seeds trained with
each loss of a set of base configs, every run evaluated on every evaluation set we hold.

    python -m descriptors.ablation --config descriptors/configs/ablation/student64-basic.yaml \\
        --config descriptors/configs/ablation/student64-distill.yaml --seeds 11 12 13 \\
        --root /tmp/distill/ablation [--prepare-only] [--summary descriptors/ablation/summary.json]

Runs are resumable: a run whose ``result.json`` exists is not trained again, and an interrupted
training resumes from its checkpoint. All runs share one data cache (``ROOT/data``), so the
arms see exactly the same patch pairs. ``--summary`` writes per-run rows and mean / std per arm.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
from pathlib import Path

import numpy as np


def _write_json(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w") as f:
        json.dump(obj, f, indent=1, sort_keys=True)
        f.write("\n")
    os.replace(tmp, path)


def seeded(cfg, seed: int):
    """``cfg`` with initialisation/batch-order seed ``seed`` (the data seed stays fixed)."""
    if cfg.data_seed is None:
        raise ValueError(f"{cfg.name}: an ablation config needs a fixed data_seed")
    return dataclasses.replace(cfg, seed=int(seed), name=f"{cfg.name}-s{seed}")


def run_one(cfg, root: Path, suite, log=print) -> dict:
    """Train (or resume) one run and evaluate it; returns its result row (also ``result.json``)."""
    from descriptors.cnn import load_cnn_descriptor
    from descriptors.train import train

    out = root / cfg.name / "result.json"
    if out.is_file():
        return json.loads(out.read_text())
    result = train(cfg, work_dir=root / cfg.name, weights_dir=root / "weights", data_dir=root / "data",
                   progress=False, log=log)
    metrics = suite.evaluate(load_cnn_descriptor(result.weights_file, binary=cfg.binary))
    row = {"run": cfg.name, "loss": cfg.loss, "teacher": cfg.teacher, "seed": cfg.seed, "steps": result.steps,
           "wall_s": round(result.wall_s, 1), "validation": result.validation, **metrics}
    _write_json(out, row)
    log(f"{cfg.name}: {json.dumps({k: round(v, 3) for k, v in metrics.items()})}")
    return row


def prepare(cfg, root: Path, log=print) -> None:
    """Build the shared patch pairs (and the teacher's codes for a distill config) once."""
    import torch

    from descriptors.patchdata import make_patch_pairs, make_validation_pairs
    from descriptors.train import _cached_pairs, _teacher_codes, load_teacher

    torch.set_num_threads(cfg.threads)
    data_key = json.dumps([dataclasses.asdict(cfg.data), cfg.patch_data_seed], sort_keys=True)
    data = root / "data"
    pairs = _cached_pairs(data / "train_pairs.npz", data_key, lambda: make_patch_pairs(cfg.data, cfg.patch_data_seed))
    _cached_pairs(data / "val_pairs.npz", data_key, lambda: make_validation_pairs(cfg.data, cfg.patch_data_seed))
    log(f"{cfg.name}: {len(pairs)} training pairs ready")
    if cfg.loss == "distill":
        teacher, _, teacher_file = load_teacher(cfg)
        _teacher_codes(teacher, teacher_file, pairs, data, data_key, cfg.threads, log)


METRICS = (
    "churchill_aligned_fpr95", "churchill_keypoints_fpr95", "graf_aligned_fpr95", "graf_keypoints_fpr95",
    "euroc_matches", "euroc_inliers", "euroc_correct", "euroc_precision",
)


def summarise(rows: list[dict]) -> dict:
    """Mean and sample std (ddof=1) of every metric per arm (base config name)."""
    arms: dict[str, list[dict]] = {}
    for row in rows:
        arms.setdefault(row["run"].rsplit("-s", 1)[0], []).append(row)
    out = {}
    for arm, members in arms.items():
        stats = {"seeds": sorted(r["seed"] for r in members)}
        for key in METRICS:
            values = np.array([r[key] for r in members], np.float64)
            stats[key] = {"mean": float(values.mean()), "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0}
        out[arm] = stats
    return out


def main(argv: list[str] | None = None) -> int:
    import torch

    from descriptors.config import load_train_config
    from descriptors.evalsuite import Suite, default_data_root

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", action="append", required=True, type=Path)
    parser.add_argument("--seeds", type=int, nargs="+", default=[11, 12, 13])
    parser.add_argument("--root", type=Path, required=True)
    parser.add_argument("--data-root", type=Path, default=default_data_root())
    parser.add_argument("--prepare-only", action="store_true")
    parser.add_argument("--summary", type=Path, help="write every run's row and the per-arm mean / std")
    ns = parser.parse_args(argv)
    torch.set_num_threads(1)
    bases = [load_train_config(p) for p in ns.config]
    for cfg in bases:
        prepare(cfg, ns.root)
    if ns.prepare_only:
        return 0
    suite = Suite(ns.data_root)
    rows = [run_one(seeded(cfg, s), ns.root, suite) for cfg in bases for s in ns.seeds]
    if ns.summary:
        _write_json(ns.summary, {"runs": rows, "arms": summarise(rows)})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
