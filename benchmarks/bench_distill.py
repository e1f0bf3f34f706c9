"""The targets of issue 12, measured and printed with PASS / FAIL (prints; not a test).

    python benchmarks/bench_distill.py [--student student64] [--twin student64-nodistill]
        [--data-root ../shared/data] [--repeats 5]
        [--summary descriptors/ablation/summary.json --arm ARM --twin-arm ARM [--candidate-run RUN]]

Quality, on every evaluation set we hold (descriptors.evalsuite: HPatches v_churchill and
Oxford graf, FPR95 in both protocols; real EuRoC V1_01 stereo frames, 650 corners per frame,
essential-matrix RANSAC inliers):
  - the distilled student beats its no-distillation twin by >= 5 % relative FPR95 on every set
    and has more real-frame inliers;
  - the student has more real-frame inliers than brief256.
With ``--summary`` the same quality targets are also read off the ablation's per-arm means over
seeds (one seed of each is what ships; the seeds' spread says how much one comparison can move).
``--candidate-run`` (one run of the summary) also prints whether that run would replace the shipped
student: lower FPR95 than it on every non-saturated set and more real-frame inliers, and the
quality targets above against the shipped twin.
Cost, one CPU thread: parameters <= 0.75x HardNet-64's; >= 1.5x faster than HyNet-64 on 500
patches; 650 patches (a keyframe) described in <= 40 ms. Time it on a quiet machine.
"""

from __future__ import annotations

import argparse
import json

SATURATED_FPR95 = 0.5  # both below this (%): a relative difference there is a handful of pairs


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def quality_targets(student: dict, twin: dict, brief: dict | None,
                    count_saturated: bool = True) -> list[tuple[str, bool, str]]:
    """(target, passed, figures) rows from evaluation-suite results (flat metric -> value);
    ``count_saturated=False``: a saturated FPR95 set always passes (shown, not counted)."""
    rows = []
    for key in sorted(k for k in student if k.endswith("_fpr95")):
        s, t = student[key], twin[key]
        gain = (t - s) / t if t > 0 else 0.0
        saturated = max(s, t) < SATURATED_FPR95
        note = (" (saturated)" if count_saturated else " (saturated, not counted)") if saturated else ""
        passed = gain >= 0.05 or (saturated and not count_saturated)
        rows.append((f"FPR95 {key[:-6]}: >= 5 % lower than the twin", passed,
                     f"{s:.2f} vs {t:.2f} % ({100 * gain:+.1f} %){note}"))
    rows.append(("real-frame inliers: more than the twin", student["euroc_inliers"] > twin["euroc_inliers"],
                 f"{student['euroc_inliers']:.1f} vs {twin['euroc_inliers']:.1f}"))
    if brief is not None:
        rows.append(("real-frame inliers: more than brief256", student["euroc_inliers"] > brief["euroc_inliers"],
                     f"{student['euroc_inliers']:.1f} vs {brief['euroc_inliers']:.1f}"))
    return rows


def beats_rows(candidate: dict, incumbent: dict) -> list[tuple[str, bool, str]]:
    """(measure, candidate better, figures) rows: lower FPR95 on every set (a saturated set, both
    below SATURATED_FPR95, is shown but always passes: its difference is a handful of pairs) and
    more real-frame inliers."""
    rows = []
    for key in sorted(k for k in candidate if k.endswith("_fpr95")):
        c, i = candidate[key], incumbent[key]
        saturated = max(c, i) < SATURATED_FPR95
        rows.append((f"FPR95 {key[:-6]}: lower", saturated or c < i,
                     f"{c:.2f} vs {i:.2f} %" + (" (saturated, not counted)" if saturated else "")))
    rows.append(("real-frame inliers: more", candidate["euroc_inliers"] > incumbent["euroc_inliers"],
                 f"{candidate['euroc_inliers']:.1f} vs {incumbent['euroc_inliers']:.1f}"))
    return rows


def run_row(summary_file: str, run: str) -> dict:
    """One run's evaluation row (metric -> value) from the ablation's summary.json."""
    runs = {r["run"]: r for r in json.loads(open(summary_file).read())["runs"]}
    if run not in runs:
        raise SystemExit(f"error: --candidate-run {run!r} is not in {summary_file}; runs: {', '.join(runs)}")
    return {k: v for k, v in runs[run].items() if k.endswith("_fpr95") or k.startswith("euroc_")}


def arm_means(summary_file: str, arm: str) -> dict:
    """Mean over seeds of every metric of one ablation arm (descriptors/ablation/summary.json)."""
    arms = json.loads(open(summary_file).read())["arms"]
    if arm not in arms:
        raise SystemExit(f"error: --arm {arm!r} is not in {summary_file}; arms: {', '.join(arms)}")
    return {k: v["mean"] for k, v in arms[arm].items() if isinstance(v, dict)}


def keyframe_ms(descriptor, repeats: int, n_corners: int = 650) -> tuple[float, int]:
    """(best-of-``repeats`` ms, corners) to describe a 752 x 480 frame's corners, patches cut too."""
    import time

    import numpy as np

    from descriptors.patchdata import procedural_texture

    image = procedural_texture(np.random.default_rng(4), 752)[:480]
    rng = np.random.default_rng(5)  # keypoints anywhere a patch fits (the time does not depend on where)
    keypoints = np.stack([rng.uniform(20, 731, n_corners), rng.uniform(20, 459, n_corners)], 1).astype(np.float32)
    descriptor.compute(image, keypoints)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        descriptor.compute(image, keypoints)
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best, len(keypoints)


def _print_rows(title: str, rows) -> None:
    print()
    print(title)
    for target, ok, figures in rows:
        print(f"  {_verdict(ok)}  {target:<52} {figures}")


def main() -> None:
    import cv2
    import torch

    from descriptors import default_registry
    from descriptors.bench import time_descriptor
    from descriptors.evalsuite import Suite, default_data_root

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--student", default="student64")
    parser.add_argument("--twin", default="student64-nodistill")
    parser.add_argument("--data-root", default=str(default_data_root()))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--summary", help="the ablation's summary.json: targets on per-arm means too")
    parser.add_argument("--arm", default="abl-distill-fixed-hardtfeat128")
    parser.add_argument("--twin-arm", default="abl-basic")
    parser.add_argument("--candidate-run", help="a run of --summary: would it replace the shipped --student?")
    args = parser.parse_args()
    if args.candidate_run and not args.summary:
        parser.error("--candidate-run needs --summary")
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    registry = default_registry()
    suite = Suite(args.data_root)
    results = {name: suite.evaluate(registry.make(name)) for name in (args.student, args.twin, "brief256")}
    print(f"{'descriptor':<22}" + "".join(f"{k:>26}" for k in results[args.student]))
    for name, r in results.items():
        print(f"{name:<22}" + "".join(f"{v:>26.3f}" for v in r.values()))
    rows = quality_targets(results[args.student], results[args.twin], results["brief256"])
    if args.summary:
        mean_rows = quality_targets(arm_means(args.summary, args.arm), arm_means(args.summary, args.twin_arm),
                                    results["brief256"])
        _print_rows(f"targets on the ablation's means over seeds: {args.arm} (twin {args.twin_arm})", mean_rows)
    if args.candidate_run:
        candidate = run_row(args.summary, args.candidate_run)
        ship_rows = beats_rows(candidate, results[args.student])
        twin_rows = quality_targets(candidate, results[args.twin], None, count_saturated=False)
        _print_rows(f"{args.candidate_run} against the shipped {args.student}", ship_rows)
        _print_rows(f"{args.candidate_run} against the shipped {args.twin}", twin_rows)
        ok = all(passed for _, passed, _ in ship_rows + twin_rows)
        print(f"{args.candidate_run}: {'would replace' if ok else 'does not beat'} the shipped {args.student}")

    student, hardnet, hynet = (registry.make(n) for n in (args.student, "hardnet64", "hynet64"))
    ratio = student.params / hardnet.params
    rows.append(("parameters <= 0.75x HardNet-64", ratio <= 0.75, f"{student.params:,} / {hardnet.params:,} = {ratio:.3f}"))
    ms_student, ms_hynet = (time_descriptor(d, repeats=args.repeats) for d in (student, hynet))
    rows.append(("speed >= 1.5x HyNet-64 (500 patches, 1 thread)", ms_hynet / ms_student >= 1.5,
                 f"{ms_hynet:.1f} / {ms_student:.1f} ms = {ms_hynet / ms_student:.1f}x"))
    ms_650 = time_descriptor(student, repeats=args.repeats, n=650)
    rows.append(("650 patches <= 40 ms (1 thread)", ms_650 <= 40.0, f"{ms_650:.1f} ms"))
    _print_rows(f"targets: {args.student} (twin {args.twin})", rows)
    print(f"{sum(ok for _, ok, _ in rows)} of {len(rows)} targets met")
    ms_frame, n = keyframe_ms(student, args.repeats)
    print(f"(for information: {args.student} describes a 752x480 frame's {n} corners, patch cutting "
          f"included, in {ms_frame:.1f} ms)")


if __name__ == "__main__":
    main()
