"""Keyframe-policy plugins: the registry, the checks on what a policy returns, scenario names."""

from __future__ import annotations

import numpy as np
import pytest

from mrsim.config.scenario import KeyframeSpec, load_scenario
from mrsim.errors import ConfigError
from mrsim.config.keyframe_policies import PolicyRegistry
from mrsim.robot.keyframes import KeyframeInputs, plugin_keyframes
from tests.mrsim.plugins_support import EXAMPLE, ROOT


def _frames(n=41, hz=20.0) -> KeyframeInputs:
    T = np.tile(np.eye(4), (n, 1, 1))
    return KeyframeInputs(np.arange(n) / hz, T, T, np.eye(3))


def _stride():
    import importlib
    import sys

    sys.path.insert(0, str(EXAMPLE))
    try:
        return importlib.import_module("mrsim_plugin_example.policy").stride_keyframes
    finally:
        sys.path.remove(str(EXAMPLE))


def test_example_stride_policy_and_indices_are_accepted():
    mask = plugin_keyframes("stride", _stride(), "ex 1", _frames(), KeyframeSpec(rate_hz=4.0))
    assert np.flatnonzero(mask).tolist() == list(range(0, 41, 5))
    as_indices = plugin_keyframes("idx", lambda f, s: np.array([0, 7, 9]), "ex 1", _frames(),
                                  KeyframeSpec())
    assert np.flatnonzero(as_indices).tolist() == [0, 7, 9]


@pytest.mark.parametrize(("policy", "needle"), [
    (lambda f, s: np.ones(3, bool), "returned shape (3,) dtype bool; expected a (41,) bool mask"),
    (lambda f, s: np.array([0, 5, 5]), "returned indices that are not increasing within 0..40"),
    (lambda f, s: np.array([0, 50]), "returned indices that are not increasing within 0..40"),
    (lambda f, s: np.arange(41) > 0, "the first frame must be a keyframe"),
    (lambda f, s: np.full(41, 0.5), "returned shape (41,) dtype float64"),
    (lambda f, s: 1 / 0, "it raised ZeroDivisionError: division by zero"),
])
def test_a_policy_returning_nonsense_is_one_line(policy, needle):
    with pytest.raises(ConfigError) as err:
        plugin_keyframes("bad", policy, "badpkg 0.2", _frames(), KeyframeSpec())
    msg = str(err.value)
    assert msg.startswith("keyframe policy plugin 'bad' (badpkg 0.2): ") and needle in msg
    assert "\n" not in msg


def test_registry_names_suggestions_and_problems():
    reg = PolicyRegistry()
    reg.register("stride", _stride(), "ex 1")
    assert reg.names() == ["motion", "parallax", "rate", "stride"]
    with pytest.raises(ConfigError, match="already registered"):
        reg.register("rate", _stride(), "ex 1")
    with pytest.raises(ConfigError, match=r"'strid' is not allowed \(did you mean 'stride'\?\); "
                                          r"allowed: motion, parallax, rate, stride"):
        reg.get("strid")
    reg.add_problem("twice", "keyframe policy plugin 'twice' is declared twice, by a 1 and by b 2")
    with pytest.raises(ConfigError, match="by a 1 and by b 2"):
        reg.check("twice")
    reg.check("motion")  # built-ins need no plugin


def test_an_unknown_policy_in_a_scenario_names_the_allowed_ones():
    with pytest.raises(ConfigError) as err:
        load_scenario(ROOT / "scenarios" / "tiny.yaml", {"keyframes.policy": "motoin"})
    assert "keyframes.policy: 'motoin' is not allowed (did you mean 'motion'?)" in str(err.value)
    assert "allowed: motion, parallax, rate" in str(err.value)
