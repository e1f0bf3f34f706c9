"""Run one scenario from Python and read its typed results.

    python examples/python_api/run_one.py [OUT_DIR]

Runs scenarios/tiny.yaml (two robots, 20 s of synthetic MH_01 and MH_02) over a 256 kbit/s
uplink, writes the run's files into OUT_DIR (default: a temporary folder) and prints a few
figures read from the result's attributes, then the same figures read back from the
summary.json the run wrote.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import mrsim

ROOT = Path(__file__).resolve().parents[2]


def main(out_dir: Path) -> None:
    scenario = mrsim.load_scenario(ROOT / "scenarios" / "tiny.yaml", {"link": "256kbps"})
    result = mrsim.run_scenario(scenario, out_dir, workers=1)
    s = result.summary
    print(f"scenario {s.scenario}: {len(s.robots)} robots, descriptor {s.descriptor}, "
          f"uplink {s.uplink_spec}")
    for r in s.robots:
        print(f"  {r.name} ({r.sequence}): ATE {r.ate_rmse_m * 100:.1f} cm, "
              f"keyframes {r.keyframes_delivered}/{r.keyframes} delivered, "
              f"uplink {r.uplink_kbps:.0f} kbit/s")
    print(f"joint ATE {s.ate_rmse_m_joint * 100:.1f} cm (odometry alone "
          f"{s.ate_rmse_m_joint_odom * 100:.1f} cm), loops accepted {s.loops_accepted}")
    inter = [lp for lp in result.loops if lp.accepted and lp.kind == "inter"]
    print(f"first inter-robot loop: {inter[0].robot_a}#{inter[0].kf_a} - "
          f"{inter[0].robot_b}#{inter[0].kf_b}, {inter[0].inliers} inliers" if inter else
          "no inter-robot loop")
    final = result.trajectories["r1"].final
    print(f"r1 final trajectory: {final.shape[0]} poses")
    again = mrsim.read_summary(out_dir)
    print(f"summary.json read back: the same summary: {again == s}")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory(prefix="mrsim-example-") as tmp:
            main(Path(tmp) / "run")
