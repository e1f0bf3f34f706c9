"""benchmarks/bench_distill.py: the ship check of an ablation run against the shipped student."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_distill", ROOT / "benchmarks" / "bench_distill.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def row(churchill_aligned, graf, inliers):
    return {"churchill_aligned_fpr95": churchill_aligned, "graf_aligned_fpr95": graf, "euroc_inliers": inliers}


def test_beats_rows_needs_every_unsaturated_set_and_more_inliers(bench):
    shipped = row(0.02, 24.0, 127.3)
    assert all(ok for _, ok, _ in bench.beats_rows(row(0.04, 23.9, 127.4), shipped))  # 0.04 vs 0.02: saturated
    assert not bench.beats_rows(row(0.0, 24.0, 130.0), shipped)[1][1]  # graf equal is not lower
    assert not bench.beats_rows(row(0.0, 20.0, 127.3), shipped)[-1][1]  # inliers equal is not more
    assert not bench.beats_rows(row(0.6, 20.0, 130.0), shipped)[0][1]  # 0.6 % is not saturated


def test_quality_targets_count_saturated_only_when_asked(bench):
    student, twin = row(0.02, 20.0, 130.0), row(0.02, 22.0, 128.0)
    counted = bench.quality_targets(student, twin, None)
    assert [ok for _, ok, _ in counted] == [False, True, True]  # 0.02 vs 0.02 is no 5 % gain
    shown = bench.quality_targets(student, twin, None, count_saturated=False)
    assert [ok for _, ok, _ in shown] == [True, True, True] and "not counted" in shown[0][2]
    assert not bench.quality_targets(row(0.0, 21.0, 130.0), twin, None)[1][1]  # -4.5 % is below 5 %


def test_run_row_reads_one_run_and_names_the_runs_it_has(bench, tmp_path):
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"runs": [{"run": "arm-s11", "seed": 11, "steps": 800, **row(0.0, 21.0, 130.0)}]}))
    assert bench.run_row(str(summary), "arm-s11") == row(0.0, 21.0, 130.0)
    with pytest.raises(SystemExit, match="'arm-s12' is not in .*runs: arm-s11"):
        bench.run_row(str(summary), "arm-s12")
