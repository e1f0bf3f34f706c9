"""The targets of issue 12, measured and printed with PASS / FAIL (prints; not a test).

    python benchmarks/bench_distill.py [--student student64] [--twin student64-nodistill]
        [--data-root ../shared/data] [--repeats 5]

Quality, on every evaluation set we hold (descriptors.evalsuite: HPatches v_churchill and
Oxford graf, FPR95 in both protocols; real EuRoC V1_01 stereo frames, 650 corners per frame,
essential-matrix RANSAC inliers):
  - the distilled student beats its no-distillation twin by >= 5 % relative FPR95 on every set
    and has more real-frame inliers;
  - the student has more real-frame inliers than brief256.
Cost, one CPU thread: parameters <= 0.75x HardNet-64's; >= 1.5x faster than HyNet-64 on 500
patches; 650 patches (a keyframe) described in <= 40 ms.
"""

from __future__ import annotations

import argparse


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def quality_targets(student: dict, twin: dict, brief: dict) -> list[tuple[str, bool, str]]:
    """(target, passed, figures) rows from three evaluation-suite results."""
    rows = []
    for key in sorted(k for k in student if k.endswith("_fpr95")):
        s, t = student[key], twin[key]
        gain = (t - s) / t if t > 0 else 0.0
        rows.append((f"FPR95 {key[:-6]}: >= 5 % lower than the twin", gain >= 0.05,
                     f"{s:.2f} vs {t:.2f} % ({100 * gain:+.1f} %)"))
    rows.append(("real-frame inliers: more than the twin", student["euroc_inliers"] > twin["euroc_inliers"],
                 f"{student['euroc_inliers']:.1f} vs {twin['euroc_inliers']:.1f}"))
    rows.append(("real-frame inliers: more than brief256", student["euroc_inliers"] > brief["euroc_inliers"],
                 f"{student['euroc_inliers']:.1f} vs {brief['euroc_inliers']:.1f}"))
    return rows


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
    args = parser.parse_args()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    registry = default_registry()
    suite = Suite(args.data_root)
    results = {name: suite.evaluate(registry.make(name)) for name in (args.student, args.twin, "brief256")}
    print(f"{'descriptor':<22}" + "".join(f"{k:>26}" for k in results[args.student]))
    for name, r in results.items():
        print(f"{name:<22}" + "".join(f"{v:>26.3f}" for v in r.values()))
    rows = quality_targets(results[args.student], results[args.twin], results["brief256"])

    student, hardnet, hynet = (registry.make(n) for n in (args.student, "hardnet64", "hynet64"))
    ratio = student.params / hardnet.params
    rows.append(("parameters <= 0.75x HardNet-64", ratio <= 0.75, f"{student.params:,} / {hardnet.params:,} = {ratio:.3f}"))
    ms_student, ms_hynet = (time_descriptor(d, repeats=args.repeats) for d in (student, hynet))
    rows.append(("speed >= 1.5x HyNet-64 (500 patches, 1 thread)", ms_hynet / ms_student >= 1.5,
                 f"{ms_hynet:.1f} / {ms_student:.1f} ms = {ms_hynet / ms_student:.1f}x"))
    ms_650 = time_descriptor(student, repeats=args.repeats, n=650)
    rows.append(("650 patches <= 40 ms (1 thread)", ms_650 <= 40.0, f"{ms_650:.1f} ms"))
    print()
    print(f"targets: {args.student} (twin {args.twin})")
    for target, ok, figures in rows:
        print(f"  {_verdict(ok)}  {target:<52} {figures}")
    print(f"{sum(ok for _, ok, _ in rows)} of {len(rows)} targets met")


if __name__ == "__main__":
    main()
