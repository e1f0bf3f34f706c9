"""architecture / mesh fields: defaults keep every centralised id, bad input is one line."""

from __future__ import annotations

from pathlib import Path

import pytest

from mrsim.config.scenario import load_scenario
from mrsim.errors import ConfigError

ROOT = Path(__file__).resolve().parents[3]
TINY = ROOT / "scenarios" / "tiny.yaml"


def test_centralised_default_keeps_the_config_hash():
    base = load_scenario(TINY)
    assert base.architecture == "centralised"
    explicit = load_scenario(TINY, {"architecture": "centralised"})
    assert explicit.config_hash() == base.config_hash()
    ignored = load_scenario(TINY, {"architecture": "centralised", "mesh.range_m": 0.5})
    assert ignored.config_hash() == base.config_hash()  # no mesh in a centralised run
    assert "architecture" not in base.to_dict() or base.to_dict()["architecture"] == "centralised"
    dec = load_scenario(TINY, {"architecture": "decentralised"})
    assert dec.config_hash() != base.config_hash()
    assert load_scenario(TINY, {"architecture": "decentralised", "mesh.range_m": 9.0}) \
        .config_hash() != dec.config_hash()


@pytest.mark.parametrize("overrides, message", [
    ({"architecture": "decentral"}, "architecture: 'decentral' is not allowed (did you mean "
                                    "'decentralised'?)"),
    ({"mesh.relays": ["r1", "r3"]}, "mesh.relays[1]: 'r3' is not a robot or radio of the "
                                    "scenario; nodes: r1, r2"),
    ({"mesh.radios": [{"name": "r1", "xyz": [0, 0, 0]}]}, "mesh.radios[0].name: 'r1' is "
                                                         "already a robot or radio name"),
    ({"mesh.radios": [{"name": "x", "xyz": [0, 0]}]}, "mesh.radios[0].xyz: [0.0, 0.0] must "
                                                      "be three numbers"),
    ({"mesh.range_m": None}, "mesh.range_m: null needs a pathloss=PROFILE link"),
    ({"mesh.link": "2Mbps,contact=1s..2s"}, "mesh.link: contact windows"),
    ({"mesh.link": "2Mbbs"}, "mesh.link: "),
    ({"mesh.on_isolated": "skip"}, "mesh.on_isolated: 'skip' is not allowed"),
])
def test_bad_mesh_input_is_one_line(overrides, message):
    with pytest.raises(ConfigError) as exc:
        load_scenario(TINY, overrides)
    text = str(exc.value)
    assert message in text and "\n" not in text


def test_pathloss_range_needs_no_range_m():
    sc = load_scenario(ROOT / "scenarios" / "mh123_mesh.yaml")
    assert sc.architecture == "decentralised"
    assert 4.0 < sc.mesh.effective_range_m() < 4.6  # -10 dBm, exponent 5: about 4.3 m
    capped = load_scenario(ROOT / "scenarios" / "mh123_mesh.yaml", {"mesh.range_m": 2.0})
    assert capped.mesh.effective_range_m() == 2.0
