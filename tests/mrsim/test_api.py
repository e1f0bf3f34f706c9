"""The public Python API: a pinned surface, lazy imports, documented entry points."""

from __future__ import annotations

import inspect
import json
import subprocess
import sys
from pathlib import Path

import pytest

import mrsim

ROOT = Path(__file__).resolve().parents[2]

# The public surface. A name may be added here and to mrsim.PUBLIC together; a name that
# vanishes from mrsim breaks users' code and fails this test.
SURFACE = {
    "load_scenario", "run_scenario", "sweep", "Scenario",
    "RunResult", "RunSummary", "RobotSummary", "Loop", "Trajectories", "read_summary",
    "summary_table", "read_results", "write_figures", "write_report",
    "MrsimError", "ConfigError", "DatasetError",
}


def _fresh(code: str) -> str:
    env_path = str(ROOT)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, env={"PYTHONPATH": env_path, "PATH": "/usr/bin:/bin"},
                         timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_no_public_name_vanishes():
    assert SURFACE <= set(mrsim.__all__)
    assert set(mrsim.__all__) == set(mrsim.PUBLIC) | {"__version__"}
    for name in SURFACE:
        assert getattr(mrsim, name) is not None, name
    assert SURFACE <= set(dir(mrsim))


def test_every_public_name_is_documented_and_lives_where_the_table_says():
    for name, (module, what) in mrsim.PUBLIC.items():
        obj = getattr(mrsim, name)
        assert what, name
        assert inspect.getdoc(obj), f"mrsim.{name} has no docstring"
        assert obj is getattr(__import__(module, fromlist=[name]), name)


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'run_scenarios'"):
        mrsim.run_scenarios  # noqa: B018


def test_import_mrsim_pulls_in_no_heavy_library():
    heavy = ("torch", "gtsam", "cv2", "matplotlib", "pandas", "simpy", "scipy", "numpy")
    loaded = json.loads(_fresh(
        "import sys, json, mrsim\n"
        f"print(json.dumps([m for m in {heavy!r} if m in sys.modules]))"))
    assert loaded == []


def test_the_cli_parser_pulls_in_no_heavy_library():
    loaded = json.loads(_fresh(
        "import sys, json\nfrom mrsim.cli import build_parser\nbuild_parser()\n"
        "print(json.dumps([m for m in ('torch', 'gtsam', 'cv2') if m in sys.modules]))"))
    assert loaded == []


def test_load_scenario_takes_a_file_or_a_dict(tmp_path):
    sc = mrsim.load_scenario(ROOT / "scenarios" / "tiny.yaml", {"link": "64kbps", "seed": 4})
    assert isinstance(sc, mrsim.Scenario)
    assert (sc.name, sc.network.uplink, sc.seed) == ("tiny", "64kbps", 4)
    data = {"name": "mine", "robots": [{"name": "a", "source": "synthetic:MH_02"}]}
    sc2 = mrsim.load_scenario(data, {"descriptor": "orb256"}, base_dir=tmp_path)
    assert (sc2.name, sc2.descriptor, sc2.base_dir) == ("mine", "orb256", str(tmp_path))
    assert data == {"name": "mine", "robots": [{"name": "a", "source": "synthetic:MH_02"}]}


def test_load_scenario_errors_name_the_field():
    with pytest.raises(mrsim.ConfigError, match="keyframes.rate_hz"):
        mrsim.load_scenario({"name": "x", "robots": [{"name": "a"}]}, {"keyframe_rate": -1})
    with pytest.raises(mrsim.ConfigError, match="unknown key 'robts'"):
        mrsim.load_scenario({"name": "x", "robts": []})


def test_run_scenario_refuses_an_out_dir_below_a_file_before_any_work(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    sc = mrsim.load_scenario(ROOT / "scenarios" / "tiny.yaml")
    with pytest.raises(mrsim.ConfigError, match="a_file, which is a file, not a folder"):
        mrsim.run_scenario(sc, blocker / "run")
    with pytest.raises(mrsim.ConfigError, match="is a file, not a folder"):
        mrsim.run_scenario(sc, blocker)
    assert blocker.read_text() == "x"


def test_cli_run_out_below_a_file_is_one_line(tmp_path, capsys):
    from mrsim.cli import main

    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    rc = main(["run", str(ROOT / "scenarios" / "tiny.yaml"), "--out", str(blocker / "x"),
               "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.count("\n") == 1 and err.startswith("mrsim: error: --out ")
    assert "which is a file, not a folder" in err
