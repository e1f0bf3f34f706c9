"""The distillation ablation: the same student, data, steps, optimiser and seeds trained with
each loss of a set of base configs, every run evaluated on every evaluation set we hold.

    python -m descriptors.ablation --config descriptors/configs/ablation/student64-basic.yaml \\
        --config descriptors/configs/ablation/student64-distill.yaml --seeds 11 12 13 \\
        --root /tmp/distill/ablation [--prepare-only] [--summary descriptors/ablation/summary.json]
        [--summary-only]

Runs are resumable: a run whose ``result.json`` exists is not trained again, and an interrupted
training resumes from its checkpoint. All runs share one data cache (``ROOT/data``), so the
arms see exactly the same patch pairs. ``--summary`` writes per-run rows and mean / std per arm;
``--summary-only`` writes it from the runs already finished (``result.json``), training nothing, and
names the runs it lacks (an arm still training is summarised over the seeds it has).

Configs with ``synthetic_world_pairs: N`` take their first N pairs from ``--world-pairs FILE.npz``
(this package never imports mrsim; the file is made by ``python -m mrsim.data.synth.patch_pairs``);
each result row records the file's content digest.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from descriptors.atomic import atomic_write_text

from descriptors.errors import DescriptorError


def _write_json(path: Path, obj) -> None:
    atomic_write_text(path, json.dumps(obj, indent=1, sort_keys=True) + "\n")


def seeded(cfg, seed: int):
    """``cfg`` with initialisation/batch-order seed ``seed`` (the data seed stays fixed)."""
    if cfg.data_seed is None:
        raise ValueError(f"{cfg.name}: an ablation config needs a fixed data_seed")
    return dataclasses.replace(cfg, seed=int(seed), name=f"{cfg.name}-s{seed}")


def load_world_pairs(path: Path | None):
    """The pairs of a ``python -m mrsim.data.synth.patch_pairs`` file (None without a path)."""
    from descriptors.patchdata import PatchPairs

    if path is None:
        return None
    if not Path(path).is_file():
        raise DescriptorError(f"--world-pairs: file not found: {path}; expected the .npz written by "
                              "python -m mrsim.data.synth.patch_pairs")
    try:
        with np.load(path) as z:
            return PatchPairs(z["anchors"], z["positives"], z["point_ids"])
    except (OSError, KeyError, ValueError) as exc:
        raise DescriptorError(f"--world-pairs: {path} is not a patch-pairs .npz ({type(exc).__name__}); "
                              "expected anchors, positives and point_ids") from None


def world_pairs_for(cfg, world_pairs):
    """The first ``cfg.synthetic_world_pairs`` of ``world_pairs`` (None when it asks for none)."""
    n = int(cfg.synthetic_world_pairs)
    if n == 0:
        return None
    if world_pairs is None:
        raise DescriptorError(f"{cfg.name}: synthetic_world_pairs = {n} needs --world-pairs FILE.npz "
                              "(python -m mrsim.data.synth.patch_pairs --pairs N --seed S --out FILE.npz)")
    if len(world_pairs) < n:
        raise DescriptorError(f"{cfg.name}: synthetic_world_pairs = {n}, but --world-pairs holds only "
                              f"{len(world_pairs)} pairs")
    return world_pairs.subset(np.arange(n))


def run_one(cfg, root: Path, suite, log=print, world_pairs=None) -> dict:
    """Train (or resume) one run and evaluate it; returns its result row (also ``result.json``)."""
    from descriptors.cnn import load_cnn_descriptor
    from descriptors.train import pairs_digest, train

    out = root / cfg.name / "result.json"
    if out.is_file():
        return json.loads(out.read_text())
    extra = world_pairs_for(cfg, world_pairs)
    result = train(cfg, work_dir=root / cfg.name, weights_dir=root / "weights", data_dir=root / "data",
                   extra_pairs=extra, progress=False, log=log)
    metrics = suite.evaluate(load_cnn_descriptor(result.weights_file, binary=cfg.binary))
    row = {"run": cfg.name, "loss": cfg.loss, "teacher": cfg.teacher, "seed": cfg.seed, "steps": result.steps,
           "wall_s": round(result.wall_s, 1), "validation": result.validation, **metrics}
    if extra is not None:
        row["world_pairs"] = {"n": len(extra), "digest": pairs_digest(extra)}
    _write_json(out, row)
    log(f"{cfg.name}: {json.dumps({k: round(v, 3) for k, v in metrics.items()})}")
    return row


def finished_rows(bases, seeds, root: Path) -> tuple[list[dict], list[str]]:
    """The result rows of the runs of ``bases`` x ``seeds`` that have finished, and the names of
    those that have not."""
    rows, missing = [], []
    for cfg in bases:
        for seed in seeds:
            name = seeded(cfg, seed).name
            out = root / name / "result.json"
            if out.is_file():
                rows.append(json.loads(out.read_text()))
            else:
                missing.append(name)
    return rows, missing


def prepare(cfg, root: Path, log=print, world_pairs=None) -> None:
    """Build the shared patch pairs (and the teacher's codes for a distill config) once."""
    import torch

    from descriptors.train import _teacher_codes, load_teacher, training_pairs

    torch.set_num_threads(cfg.threads)
    data = root / "data"
    pairs, _, data_key = training_pairs(cfg, data, world_pairs_for(cfg, world_pairs))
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


COLUMNS = {  # README column -> metric (FPR95 in %, EuRoC figures mean per stereo pair)
    "churchill aligned": "churchill_aligned_fpr95", "churchill keypoints": "churchill_keypoints_fpr95",
    "graf aligned": "graf_aligned_fpr95", "graf keypoints": "graf_keypoints_fpr95",
    "EuRoC matches": "euroc_matches", "EuRoC E-inliers": "euroc_inliers", "EuRoC correct": "euroc_correct",
    "precision": "euroc_precision",
}


def markdown_table(arms: dict) -> str:
    """The per-arm mean +- sample std of every metric as a Markdown table."""
    lines = ["| arm | seeds | " + " | ".join(COLUMNS) + " |", "|---" * (len(COLUMNS) + 2) + "|"]
    for arm, stats in arms.items():
        digits = [3 if key == "euroc_precision" else 2 for key in COLUMNS.values()]
        cells = [f"{stats[key]['mean']:.{d}f} +- {stats[key]['std']:.{d}f}" for key, d in zip(COLUMNS.values(), digits)]
        lines.append(f"| {arm} | {len(stats['seeds'])} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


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
    parser.add_argument("--summary-only", action="store_true",
                        help="write --summary from the runs already finished; train nothing")
    parser.add_argument("--world-pairs", type=Path,
                        help="pairs for configs with synthetic_world_pairs > 0 (python -m mrsim.data.synth.patch_pairs)")
    ns = parser.parse_args(argv)
    torch.set_num_threads(1)
    bases = [load_train_config(p) for p in ns.config]
    if ns.summary_only:
        if ns.summary is None:
            raise DescriptorError("--summary-only needs --summary FILE.json (where to write the summary)")
        rows, missing = finished_rows(bases, ns.seeds, ns.root)
        if not rows:
            raise DescriptorError(f"--summary-only: no finished run under {ns.root} (no */result.json of these configs)")
        if missing:
            print(f"not finished (left out): {', '.join(missing)}", file=sys.stderr)
        _summarise_to(ns.summary, rows)
        return 0
    world_pairs = load_world_pairs(ns.world_pairs)
    for cfg in bases:
        prepare(cfg, ns.root, world_pairs=world_pairs)
    if ns.prepare_only:
        return 0
    suite = Suite(ns.data_root)
    rows = [run_one(seeded(cfg, s), ns.root, suite, world_pairs=world_pairs) for cfg in bases for s in ns.seeds]
    if ns.summary:
        _summarise_to(ns.summary, rows)
    return 0


def _summarise_to(path: Path, rows: list[dict]) -> None:
    arms = summarise(rows)
    _write_json(path, {"runs": rows, "arms": arms})
    print(markdown_table(arms))


def cli(argv: list[str] | None = None) -> int:
    """``main`` with user errors (a bad config, a missing file) as one line and exit status 1."""
    try:
        return main(argv)
    except DescriptorError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(cli())
