"""Check the synthetic world's image statistics against real EuRoC cam0 frames (issue 11).

Prints the four calibration statistics of the issue's table for the synthetic sequences
(rendered with ``--appearance``) against the real frames, their ratio, and PASS/FAIL against the
target band (synthetic within 0.6-1.6x of real), plus the temporal noise, which is matched to
the real one rather than banded:

* Laplacian variance (sharpness / texture energy),
* Shi-Tomasi corners, ``goodFeaturesToTrack(img, 3000, 0.01, 10)``,
* flat fraction (Sobel 3x3 gradient magnitude < 10),
* static camera, frames 10 apart: BRIEF-256 mutual + ratio-0.8 matches of 650 corners that
  survive F-RANSAC.

    python benchmarks/calibrate_realism.py [--appearance euroc] [--sequence MH_01 MH_02 MH_03]
        [--real ASL_FOLDER ...] [--frames 40] [--static-pairs 24]

Each side's figure is the median over its frames (40 spread over each flight) or static pairs.
Rendered frames go through the normal frame cache (``$MRSIM_CACHE``); moving windows are not
measured here (``mrsim data realism`` shows them). Exit status 0 when every banded statistic
passes, 1 otherwise (2 without real frames).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

BAND = (0.6, 1.6)
CALIBRATED = ("laplacian_var", "shi_tomasi_corners", "flat_fraction", "static_brief_inliers")
SHOWN = ("temporal_noise_dn",)


def default_appearance() -> str | None:
    """``euroc`` where the synthetic world has appearances, else None (its only world)."""
    from mrsim.data import synth

    return "euroc" if "euroc" in tuple(getattr(synth, "APPEARANCES", ())) else None


def verdict(ratio: float, band: tuple[float, float] = BAND) -> str:
    if not math.isfinite(ratio):
        return "n/a"
    return "PASS" if band[0] <= ratio <= band[1] else "FAIL"


def main(argv: list[str] | None = None) -> int:
    from mrsim.data.realism.report import DEFAULT_SEQUENCES, build_report, default_real_folders
    from mrsim.errors import MrsimError

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--appearance", default=None,
                    help="synthetic appearance (default: euroc, where the world has appearances)")
    ap.add_argument("--sequence", nargs="+", default=list(DEFAULT_SEQUENCES))
    ap.add_argument("--real", nargs="+", type=Path, default=None,
                    help="real ASL folders (default: the shared euroc_v101_micro)")
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--static-pairs", type=int, default=24)
    a = ap.parse_args(argv)
    appearance = a.appearance or default_appearance()
    real = tuple(a.real or default_real_folders())
    if not real:
        print("no real frames: give --real ASL_FOLDER (or put the shared data beside the "
              "repository)", file=sys.stderr)
        return 2
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        report = build_report(tuple(a.sequence), real, appearance=appearance, frames=a.frames,
                              static_windows=a.static_pairs, moving_windows=0)
    except MrsimError as exc:
        print(f"calibrate_realism: error: {exc}", file=sys.stderr)
        return 2
    wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    rows = {r.key: r for r in report.rows()}
    print(f"synthetic {', '.join(s.name for s in report.of_kind('synthetic'))} "
          f"(appearance {appearance or 'default'}) against real "
          f"{', '.join(s.name for s in report.of_kind('real'))}; target band "
          f"{BAND[0]}-{BAND[1]}x of real\n")
    labels = [rows[k].label for k in CALIBRATED + SHOWN]
    width = max(map(len, labels))
    print(f"{'statistic':<{width}}  {'synthetic':>9}  {'real':>7}  {'ratio':>6}  verdict")
    failed = 0
    for key in CALIBRATED + SHOWN:
        r = rows[key]
        result = verdict(r.ratio) if key in CALIBRATED else "(match the real noise)"
        failed += result != "PASS" and key in CALIBRATED
        ratio = f"{r.ratio:.2f}x" if math.isfinite(r.ratio) else "-"
        synthetic = r.fmt.format(r.synthetic) if math.isfinite(r.synthetic) else "-"
        real_text = r.fmt.format(r.real) if math.isfinite(r.real) else "-"
        print(f"{r.label:<{width}}  {synthetic:>9}  {real_text:>7}  {ratio:>6}  {result}")
    print(f"\n{len(CALIBRATED) - failed}/{len(CALIBRATED)} within the band; "
          f"{wall_s:.1f} s wall, {cpu_s:.1f} s CPU")
    for note in report.notes():
        print(note)
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
