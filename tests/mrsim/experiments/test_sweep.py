"""Sweep definitions: loading, validation, grid expansion, hashing and the loss axis."""

from __future__ import annotations

import pytest

from mrsim.errors import ConfigError
from mrsim.experiments.sweep import RunPoint, load_sweep, loss_overrides, plan_sweep
from tests.mrsim.experiments.test_sweep_support import (  # noqa: F401 - fixture
    GRID,
    _links_checked_only_when_netmodels_exists,
    write_scenario,
    write_sweep,
)


def test_full_grid_expands_in_order_last_axis_fastest(tmp_path):
    spec = load_sweep(write_sweep(tmp_path, GRID))
    points = spec.points()
    assert len(points) == 12
    assert points[0].values == (("descriptor", "orb256"), ("link", "64kbps"), ("seed", 1))
    assert points[1].values == (("descriptor", "orb256"), ("link", "64kbps"), ("seed", 2))
    assert points[-1].values == (("descriptor", "brief256"), ("link", "unlimited"), ("seed", 2))
    assert spec.name == "sweep" and spec.base == (tmp_path / "tiny.yaml").resolve()


def test_plan_resolves_each_point_and_hashes_its_configuration(tmp_path):
    plan = plan_sweep(load_sweep(write_sweep(tmp_path, GRID)))
    assert len(plan.runs) == 12 and plan.duplicates == 0
    assert len({r.run_id for r in plan.runs}) == 12
    run = plan.runs[2]  # orb256, 512kbps, seed 1
    assert run.scenario.descriptor == "orb256"
    assert run.scenario.network.uplink == "512kbps"
    assert run.scenario.seed == 1
    assert run.run_id == run.scenario.config_hash()


def test_the_same_definition_gives_the_same_hashes(tmp_path):
    a = plan_sweep(load_sweep(write_sweep(tmp_path / "a", GRID)))
    reordered = GRID.replace("[1, 2]", "[2, 1]")
    b = plan_sweep(load_sweep(write_sweep(tmp_path / "b", reordered)))
    assert a.fingerprint() == b.fingerprint()
    assert [r.run_id for r in a.runs] != [r.run_id for r in b.runs]  # order differs, set equal


def test_points_with_the_same_configuration_run_once(tmp_path):
    body = "base: tiny.yaml\naxes:\n  descriptor: [brief256, brief256]\n  keyframe_rate: [4, 4.0]\n"
    plan = plan_sweep(load_sweep(write_sweep(tmp_path, body)))
    assert len(plan.runs) == 1 and plan.duplicates == 3


def test_explicit_runs_are_crossed_with_the_grid_and_carry_labels(tmp_path):
    body = """\
base: tiny.yaml
set: {keyframes.policy: rate}
runs:
  - {label: ccm-like, descriptor: orb256, keyframe_rate: 2, features: 1000}
  - {descriptor: brief256}
axes:
  seed: [1, 2, 3]
"""
    spec = load_sweep(write_sweep(tmp_path, body))
    plan = plan_sweep(spec)
    assert len(plan.runs) == 6
    first = plan.runs[0]
    assert first.label == "ccm-like"
    assert first.scenario.keyframes.rate_hz == 2.0 and first.scenario.features.extra == 1000
    assert plan.runs[3].label == "" and plan.runs[3].scenario.descriptor == "brief256"
    assert spec.keys() == ["label", "descriptor", "keyframe_rate", "features", "seed"]


def test_loss_axis_appends_a_loss_term_to_the_uplink(tmp_path):
    body = "base: tiny.yaml\naxes:\n  link: [64kbps, unlimited]\n  loss: [0, 0.01, 0.005]\n"
    plan = plan_sweep(load_sweep(write_sweep(tmp_path, body)))
    uplinks = [r.scenario.network.uplink for r in plan.runs]
    assert uplinks == ["64kbps", "64kbps,1%-loss", "64kbps,0.5%-loss",
                       "unlimited", "unlimited,1%-loss", "unlimited,0.5%-loss"]


def test_loss_reaches_per_robot_uplinks_too(tmp_path):
    scenario = write_scenario(tmp_path, """\
name: own
robots:
  - {name: a, uplink: 128kbps}
  - {name: b}
""")
    from mrsim.config.scenario import load_scenario

    sc = load_scenario(scenario)
    assert loss_overrides(sc, 0.02) == {
        "network.uplink": "unlimited,2%-loss", "robots.0.uplink": "128kbps,2%-loss"
    }
    assert loss_overrides(sc, 0.0) == {}


def test_scenario_axis_switches_the_base_file(tmp_path):
    write_scenario(tmp_path, "name: one\nrobots: [{name: a}]\n", name="one.yaml")
    write_scenario(tmp_path, "name: three\nrobots: [{name: a}, {name: b}, {name: c}]\n",
                   name="three.yaml")
    body = "base: one.yaml\naxes:\n  scenario: [one.yaml, three.yaml]\n  seed: [1]\n"
    plan = plan_sweep(load_sweep(write_sweep(tmp_path, body)))
    assert [len(r.scenario.robots) for r in plan.runs] == [1, 3]
    assert RunPoint(plan.runs[1].point.values).describe() == "scenario=three seed=1"


@pytest.mark.parametrize("body, message", [
    ("base: tiny.yaml\naxes:\n  linkk: [64kbps]\n", "did you mean 'link'"),
    ("base: tiny.yaml\naxes:\n  keyframes.rate: [2]\n", "did you mean 'keyframes.rate_hz'"),
    ("base: tiny.yaml\naxis:\n  link: [64kbps]\n", "did you mean 'axes'"),
    ("base: tiny.yaml\naxes:\n  link: 64kbps\n", "axes.link: expected a non-empty list"),
    ("base: tiny.yaml\naxes:\n  loss: [0.5, 2]\n", "axes.loss: 2 must be a loss fraction"),
    ("base: missing.yaml\n", "scenario file not found"),
    ("axes: {seed: [1]}\n", "'base' (the base scenario file) is required"),
    ("base: tiny.yaml\nruns: [{seed: 1}]\naxes: {seed: [2]}\n", "runs[0].seed: 'seed' is also an axis"),
    ("base: tiny.yaml\nset: {loss: 0.1}\n", "set.loss: 'loss' belongs under axes or runs"),
    ("base: tiny.yaml\naxes: {seed: [1\n", "invalid YAML"),
])
def test_bad_definitions_are_refused_with_one_clear_line(tmp_path, body, message):
    with pytest.raises(ConfigError) as err:
        load_sweep(write_sweep(tmp_path, body))
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_bad_values_name_the_run(tmp_path):
    body = "base: tiny.yaml\naxes:\n  descriptor: [brief256, orb265]\n"
    with pytest.raises(ConfigError) as err:
        plan_sweep(load_sweep(write_sweep(tmp_path, body)))
    text = str(err.value)
    assert "run 2 (descriptor=orb265)" in text and "did you mean 'orb256'" in text
