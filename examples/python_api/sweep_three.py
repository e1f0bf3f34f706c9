"""Sweep three uplink capacities from Python and tabulate the results.

    python examples/python_api/sweep_three.py [OUT_DIR]

Runs scenarios/tiny.yaml, shortened to 8 s, over 32 kbit/s, 128 kbit/s and an unlimited
uplink into a sweep folder (default: a temporary one), as ``mrsim sweep`` would, then reads
the sweep's results table (pandas) and each run's typed summary.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import mrsim

ROOT = Path(__file__).resolve().parents[2]
LINKS = ["32kbps", "128kbps", "unlimited"]


def main(out_dir: Path) -> None:
    report = mrsim.sweep(ROOT / "scenarios" / "tiny.yaml", {"link": LINKS}, out_dir,
                         fixed={"duration_s": 8}, workers=1)
    print(f"{report.total} runs, {report.finished} finished now, {len(report.failed)} failed")
    table = mrsim.read_results(out_dir)
    print(f"{'uplink':>10}  {'joint ATE cm':>12}  {'delivered':>9}  {'kbit/s/robot':>12}")
    for link in LINKS:
        row = table[table["uplink"] == link].iloc[0]
        s = mrsim.read_summary(out_dir / "runs" / row["run"])
        delivered = sum(r.keyframes_delivered for r in s.robots)
        made = sum(r.keyframes for r in s.robots)
        print(f"{link:>10}  {s.ate_rmse_m_joint * 100:12.1f}  {delivered:>4}/{made:<4}  "
              f"{row['uplink_kbps']:12.1f}")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory(prefix="mrsim-example-") as tmp:
            main(Path(tmp) / "sweep")
