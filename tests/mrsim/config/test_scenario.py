from pathlib import Path

import pytest

from mrsim.config.scenario import load_scenario, resolve_key, scenario_from_dict
from mrsim.errors import ConfigError

ROOT = Path(__file__).resolve().parents[3]
BASE = {"name": "t", "robots": [{"name": "a", "source": "synthetic:MH_01"}]}


@pytest.mark.parametrize("name", ["mh123", "mh1", "mh2", "mh3", "tiny"])
def test_shipped_scenarios_load(name):
    sc = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    assert sc.name == name and sc.robots


def test_mh123_is_the_paper_setting():
    sc = load_scenario(ROOT / "scenarios" / "mh123.yaml")
    assert [r.source for r in sc.robots] == ["synthetic:MH_01", "synthetic:MH_02", "synthetic:MH_03"]
    assert sc.keyframes.rate_hz == 7 and sc.features.window == 150 and sc.features.extra == 500


def test_overrides_and_aliases():
    sc = scenario_from_dict(BASE, {"link": "128kbps", "keyframe_rate": 2, "seed": 5,
                                   "server.min_inliers": 30})
    assert sc.network.uplink == "128kbps" and sc.keyframes.rate_hz == 2.0 and sc.seed == 5
    assert sc.server.min_inliers == 30


def test_same_config_same_hash():
    a = scenario_from_dict(BASE, {"seed": 1})
    b = scenario_from_dict(BASE, {"seed": 1})
    c = scenario_from_dict(BASE, {"seed": 2})
    assert a.config_hash() == b.config_hash() != c.config_hash()


@pytest.mark.parametrize("data,overrides,match", [
    ({**BASE, "keyframe": {}}, {}, r"unknown key 'keyframe' \(did you mean 'keyframes'\?\)"),
    ({**BASE, "keyframes": {"rate": 7}}, {}, r"unknown key 'keyframes.rate' \(did you mean 'rate_hz'\?\)"),
    (BASE, {"keyframes.rate_hz": 0}, r"keyframes.rate_hz: 0.0 must be greater than 0"),
    (BASE, {"keyframes.rate_hz": -3}, r"keyframes.rate_hz"),
    (BASE, {"send.policy": "latest"}, r"send.policy: 'latest' is not allowed \(did you mean 'latest-only'\?\)"),
    (BASE, {"link": "128kpbs"}, r"network.uplink: .*kpbs"),
    (BASE, {"descriptor": "brief265"}, r"descriptor: .*brief265.*did you mean 'brief256'"),
    (BASE, {"seed": "x"}, r"seed: expected a whole number"),
    ({"name": "t", "robots": []}, {}, r"at least one robot"),
    ({"name": "t", "robots": [{"name": "a"}, {"name": "a"}]}, {}, r"duplicate robot name 'a'"),
    (BASE, {"server.workers": 0}, r"server.workers: 0 must be at least 1"),
    (BASE, {"server.workers": 2, "architecture": "decentralised"},
     r"server.workers: 2 .* only 1 \(the default\) is allowed with architecture: decentralised"),
    (BASE, {"server.pnp_method": "usac"}, r"server.pnp_method: 'usac' is not allowed \(did you mean 'usac-fast'\?\)"),
])
def test_bad_input_names_field_and_value(data, overrides, match):
    with pytest.raises(ConfigError, match=match):
        scenario_from_dict(data, overrides)


def test_unknown_override_key_suggests():
    with pytest.raises(ConfigError, match=r"did you mean 'descriptor'"):
        resolve_key("descriptr")


def test_bad_yaml_names_file_and_line(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\nrobots: [\n  - a: 1\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: line \d+: invalid YAML"):
        load_scenario(p)


def test_missing_file():
    with pytest.raises(ConfigError, match="scenario file not found"):
        load_scenario("/nonexistent/x.yaml")


def test_world_appearance_field_alias_and_errors():
    assert scenario_from_dict(BASE).world.appearance == "euroc"
    assert scenario_from_dict(BASE, {"appearance": "hard"}).world.appearance == "hard"
    assert scenario_from_dict(BASE, {"world.appearance": "easy"}).world.appearance == "easy"
    with pytest.raises(ConfigError, match=r"world.appearance: unknown appearance 'eazy' "
                                          r"\(did you mean 'easy'\?\); allowed: easy, euroc, hard"):
        scenario_from_dict(BASE, {"world.appearance": "eazy"})


def test_run_ids_change_only_where_the_world_changed():
    """The easy world is the one every run before the field was made in: its runs keep their
    ids. Real folders do not depend on the appearance at all."""
    import hashlib
    import json

    from mrsim.config.schema import to_dict

    easy = scenario_from_dict(BASE, {"world.appearance": "easy"})
    legacy = to_dict(easy, for_hash=True)
    legacy.pop("world")  # what the hash was made of before world.appearance existed
    blob = json.dumps(legacy, sort_keys=True, separators=(",", ":"))
    assert easy.config_hash() == hashlib.sha256(blob.encode()).hexdigest()[:16]
    hashes = {scenario_from_dict(BASE, {"world.appearance": a}).config_hash()
              for a in ("easy", "euroc", "hard")}
    assert len(hashes) == 3
    real = {"name": "t", "robots": [{"name": "a", "source": "/data/MH_01_easy"}]}
    assert (scenario_from_dict(real, {"world.appearance": "hard"}).config_hash()
            == scenario_from_dict(real, {"world.appearance": "easy"}).config_hash())


def test_run_ids_keep_the_old_estimator_out_of_the_hash():
    """server.pnp_method's default became poselib; ransac (the default every run before was
    made with) stays out of the hash, so those runs keep their ids, and the new default is in it."""
    import hashlib
    import json

    from mrsim.config.schema import to_dict

    ransac = scenario_from_dict(BASE, {"server.pnp_method": "ransac"})
    legacy = to_dict(ransac, for_hash=True)
    assert "pnp_method" not in legacy["server"]
    blob = json.dumps(legacy, sort_keys=True, separators=(",", ":"))
    assert ransac.config_hash() == hashlib.sha256(blob.encode()).hexdigest()[:16]
    default = scenario_from_dict(BASE)
    assert default.server.pnp_method == "poselib"
    assert to_dict(default, for_hash=True)["server"]["pnp_method"] == "poselib"
    hashes = {scenario_from_dict(BASE, {"server.pnp_method": m}).config_hash()
              for m in ("ransac", "usac-fast", "poselib")}
    assert len(hashes) == 3
