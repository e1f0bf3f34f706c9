"""Check that two `mrsim run` output folders hold the same results (to 1e-12).

    python benchmarks/compare_runs.py BEFORE_DIR AFTER_DIR [--tol 1e-12]
    python benchmarks/compare_runs.py --pairs BEFORE_ROOT AFTER_ROOT   # every sub-folder

Compares ``summary.json`` (every number, string and list, recursively; wall-clock and memory
fields are left out since they measure the machine), every CSV table (``loops.csv``,
``messages.csv``, ``keyframes.csv``, ...: same header, same rows, numbers within the tolerance)
and every trajectory file under ``trajectories/``. Prints one line per difference (at most
``--show`` per file) and exits 1 when anything differs, 0 when all agree.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

# summary.json fields that measure the machine, not the simulation
MACHINE_FIELDS = ("wall_s", "peak_rss_mb", "cpu_s", "extract_s", "extracted")


def _num(x) -> float | None:
    if isinstance(x, bool):
        return None
    if isinstance(x, (int, float)):
        return float(x)
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


def same_value(a, b, tol: float) -> bool:
    """Equal strings, or numbers within ``tol`` (relative to the larger magnitude, at least 1)."""
    if a == b:
        return True
    fa, fb = _num(a), _num(b)
    if fa is None or fb is None:
        return False
    if math.isnan(fa) and math.isnan(fb):
        return True
    return abs(fa - fb) <= tol * max(1.0, abs(fa), abs(fb))


def diff_json(a, b, tol: float, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k in MACHINE_FIELDS:
                continue
            if k not in a or k not in b:
                out.append(f"{where}.{k}: only in {'after' if k in b else 'before'}")
                continue
            out += diff_json(a[k], b[k], tol, f"{where}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items before, {len(b)} after"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in diff_json(x, y, tol, f"{where}[{i}]")]
    return [] if same_value(a, b, tol) else [f"{where}: {a!r} before, {b!r} after"]


def _rows(path: Path) -> list[list[str]]:
    text = path.read_text()
    if path.suffix == ".csv":
        return [row for row in csv.reader(text.splitlines())]
    return [line.split() for line in text.splitlines() if line and not line.startswith("#")]


def diff_table(a: Path, b: Path, tol: float) -> list[str]:
    ra, rb = _rows(a), _rows(b)
    out = []
    if len(ra) != len(rb):
        out.append(f"{len(ra)} rows before, {len(rb)} after")
    for i, (x, y) in enumerate(zip(ra, rb)):
        if len(x) != len(y):
            out.append(f"row {i}: {len(x)} fields before, {len(y)} after")
            continue
        for j, (u, v) in enumerate(zip(x, y)):
            if not same_value(u, v, tol):
                out.append(f"row {i} field {j}: {u!r} before, {v!r} after")
    return out


def compare_dirs(before: Path, after: Path, tol: float, show: int = 5) -> list[str]:
    """Every difference between two run folders, one line each ('' files compared: none)."""
    problems = []
    sa, sb = before / "summary.json", after / "summary.json"
    for p in (sa, sb):
        if not p.is_file():
            return [f"{p} is missing (not a finished run)"]
    diffs = diff_json(json.loads(sa.read_text()), json.loads(sb.read_text()), tol, "summary")
    problems += diffs[:show] + ([f"summary: {len(diffs) - show} more"] if len(diffs) > show else [])
    files = sorted({p.relative_to(before) for p in before.rglob("*")
                    if p.suffix in (".csv", ".tum")} |
                   {p.relative_to(after) for p in after.rglob("*") if p.suffix in (".csv", ".tum")})
    for rel in files:
        pa, pb = before / rel, after / rel
        if not pa.is_file() or not pb.is_file():
            problems.append(f"{rel}: only in {'after' if pb.is_file() else 'before'}")
            continue
        d = diff_table(pa, pb, tol)
        problems += [f"{rel}: {x}" for x in d[:show]]
        if len(d) > show:
            problems.append(f"{rel}: {len(d) - show} more differences")
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--tol", type=float, default=1e-12)
    ap.add_argument("--show", type=int, default=5, help="differences shown per file")
    ap.add_argument("--pairs", action="store_true",
                    help="compare every sub-folder of BEFORE with the same-named one of AFTER")
    a = ap.parse_args(argv)
    pairs = ([(d, a.after / d.name) for d in sorted(a.before.iterdir()) if d.is_dir()]
             if a.pairs else [(a.before, a.after)])
    bad = 0
    for before, after in pairs:
        problems = compare_dirs(before, after, a.tol, a.show)
        print(f"{'SAME' if not problems else 'DIFFERENT'}: {before} vs {after}")
        for p in problems:
            print(f"  {p}")
        bad += bool(problems)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
