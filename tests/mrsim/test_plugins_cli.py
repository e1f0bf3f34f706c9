"""Plugins seen from the command line, in fresh processes that see fake installed distributions
(the example package, and a package of broken plugins): ``descriptors list`` / ``check``, the
missing-vocabulary line, and one short run with a plugin descriptor, policy and link."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.mrsim.plugins_support import (
    EXAMPLE,
    ROOT,
    assert_one_line_error,
    mrsim_cli,
    write_dist,
)

EXAMPLE_ENTRY_POINTS = {
    "mrsim.descriptors": {"rp64sift": "mrsim_plugin_example.descriptor:PLUGIN"},
    "mrsim.keyframe_policies": {"stride": "mrsim_plugin_example.policy:stride_keyframes"},
    "mrsim.links": {"toy-radio": "mrsim_plugin_example.link:PLUGIN"},
}

BAD_MODULE = """
    import os

    import numpy as np

    from descriptors.plugins import DescriptorPlugin
    from mrsim_plugin_example.descriptor import RandomProjectionSift
    from netmodels.plugins import LinkPlugin
    from tests.mrsim.plugins_support import Overtaking


    class Wide(RandomProjectionSift):
        def compute(self, image, keypoints_xy):
            kept, desc = super().compute(image, keypoints_xy)
            if os.environ.get("BAD_PLUGINS_WIDE"):
                return kept, np.zeros((len(kept), 9), np.uint8)
            return kept, desc


    def _raises():
        raise ZeroDivisionError("division by zero")


    WIDE = DescriptorPlugin(Wide, bits=64, binary=True)
    RAISES = DescriptorPlugin(_raises, bits=64, binary=True)
    LIAR = DescriptorPlugin(RandomProjectionSift, bits=128, binary=True)


    def bad_policy(frames, spec):
        return np.ones(3, dtype=bool)


    OVERTAKING = LinkPlugin(Overtaking)
"""

BAD_ENTRY_POINTS = {
    "mrsim.descriptors": {"wide": "bad_plugins:WIDE", "raises": "bad_plugins:RAISES",
                          "liar": "bad_plugins:LIAR"},
    "mrsim.keyframe_policies": {"badpolicy": "bad_plugins:bad_policy"},
    "mrsim.links": {"overtaking": "bad_plugins:OVERTAKING"},
}


@pytest.fixture(scope="module")
def dists(tmp_path_factory):
    root = tmp_path_factory.mktemp("dists")
    example = write_dist(root / "example", "mrsim-plugin-example", "0.1.0",
                         EXAMPLE_ENTRY_POINTS, {})
    bad = write_dist(root / "bad", "bad-plugins", "0.9", BAD_ENTRY_POINTS,
                     {"bad_plugins": BAD_MODULE})
    dup = write_dist(root / "dup", "dup-plugins", "1.0",
                     {"mrsim.descriptors": {"rp64sift": "bad_plugins:WIDE"}}, {})
    return {"good": [example, EXAMPLE], "bad": [example, EXAMPLE, bad], "dup": [dup, example, EXAMPLE, bad]}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A cache of our own for features and vocabularies, reading the shared rendered frames."""
    from mrsim.cache import cache_root

    root = tmp_path_factory.mktemp("cache")
    for part in ("synth-frames", "synth-world"):
        shared = cache_root() / part
        if shared.is_dir():
            (root / part).symlink_to(shared)
    return {"MRSIM_CACHE": str(root)}


def test_list_shows_plugins_with_their_origin(dists):
    proc = mrsim_cli("descriptors", "list", paths=dists["bad"])
    assert proc.returncode == 0, proc.stderr
    rows = {line.split()[0]: line for line in proc.stdout.splitlines()}
    assert "mrsim-plugin-example 0.1.0" in rows["rp64sift"] and "64 bits  binary" in rows["rp64sift"]
    assert "bad-plugins 0.9" in rows["liar"] and "built-in" in rows["brief256"]


def test_check_passes_a_good_plugin_and_fails_bad_ones_in_one_line(dists):
    ok = mrsim_cli("descriptors", "check", "rp64sift", paths=dists["good"])
    assert ok.returncode == 0 and "descriptor 'rp64sift' passes the contract" in ok.stdout, ok.stderr
    wide = mrsim_cli("descriptors", "check", "wide", paths=dists["bad"], env={"BAD_PLUGINS_WIDE": "1"})
    assert_one_line_error(wide, "descriptor 'wide' fails the contract: output shape and wire size")
    assert "FAIL output shape and wire size" in wide.stdout and "(bad-plugins 0.9)" in wide.stdout
    assert_one_line_error(mrsim_cli("descriptors", "check", "raises", paths=dists["bad"]),
                          "descriptor plugin 'raises' (bad-plugins 0.9): its factory raised "
                          "ZeroDivisionError: division by zero")
    assert_one_line_error(mrsim_cli("descriptors", "check", "liar", paths=dists["bad"]),
                          "descriptor plugin 'liar' (bad-plugins 0.9): registered as bits=128 "
                          "binary=True, its factory built bits=64 binary=True")
    dup = mrsim_cli("descriptors", "check", "rp64sift", paths=dists["dup"])
    assert_one_line_error(dup, "plugin 'rp64sift' is declared twice", "dup-plugins 1.0",
                          "mrsim-plugin-example 0.1.0")


def test_a_run_without_vocabulary_names_the_command_at_once(dists, cache, tmp_path):
    proc = mrsim_cli("run", str(ROOT / "scenarios" / "tiny.yaml"), "--descriptor", "rp64sift",
                     "--out", str(tmp_path / "run"), paths=dists["good"], env=cache)
    assert_one_line_error(proc, "no vocabulary for descriptor 'rp64sift'",
                          "`mrsim vocab build --descriptor rp64sift`")
    assert not (tmp_path / "run").exists()


def test_bad_plugin_names_in_a_scenario_are_one_line(dists, cache, tmp_path):
    tiny = str(ROOT / "scenarios" / "tiny.yaml")
    assert_one_line_error(mrsim_cli("run", tiny, "--link", "plugin:toy-radio:rate=1",
                                    paths=dists["good"], env=cache),
                          "network.uplink: link plugin 'toy-radio' (mrsim-plugin-example 0.1.0): "
                          "ValueError: unknown option 'rate'; allowed: rate_kbps, latency_ms, loss")
    assert_one_line_error(mrsim_cli("run", tiny, "--set", "keyframes.policy=strid",
                                    paths=dists["good"], env=cache),
                          "keyframes.policy: 'strid' is not allowed (did you mean 'stride'?)")


def test_a_short_run_with_plugin_descriptor_policy_and_link(dists, cache, tmp_path):
    built = mrsim_cli("vocab", "build", "--descriptor", "rp64sift", "--views-per-image", "1",
                      "--depth", "2", paths=dists["good"], env=cache)
    assert built.returncode == 0, built.stderr
    assert Path(cache["MRSIM_CACHE"]) / "vocab" in Path(built.stdout.split()[1].rstrip(":")).parents
    out = tmp_path / "run"
    proc = mrsim_cli("run", str(ROOT / "scenarios" / "tiny.yaml"), "--descriptor", "rp64sift",
                     "--link", "plugin:toy-radio:rate_kbps=512;loss=0.1", "--set",
                     "keyframes.policy=stride", "--set", "duration_s=3", "--workers", "1",
                     "--quiet", "--out", str(out), paths=dists["good"], env=cache)
    assert proc.returncode == 0, proc.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["descriptor"] == "rp64sift"
    assert s["link"] == {"plugin": "toy-radio", "args": "rate_kbps=512;loss=0.1",
                         "package": "mrsim-plugin-example 0.1.0", "rate_bps": 512000.0,
                         "spec": "plugin:toy-radio:rate_kbps=512;loss=0.1"}
    for r in s["robots"]:  # stride at 4 Hz on the 20 Hz camera: frames 0, 5, 10, ... of 3 s
        assert r["keyframes"] == 13
        assert 0 < r["keyframes_delivered"] <= r["keyframes"]


def test_bad_policy_and_link_plugins_stop_a_run_with_one_line(dists, tmp_path):
    """brief256 on the shared cache (warm): the policy fails before the simulation, the link
    inside it; neither with a traceback."""
    tiny = str(ROOT / "scenarios" / "tiny.yaml")
    common = ("--set", "duration_s=3", "--workers", "1", "--quiet")
    assert_one_line_error(mrsim_cli("run", tiny, "--set", "keyframes.policy=badpolicy", *common,
                                    "--out", str(tmp_path / "a"), paths=dists["bad"]),
                          "keyframe policy plugin 'badpolicy' (bad-plugins 0.9): returned shape "
                          "(3,) dtype bool; expected a (")
    assert_one_line_error(mrsim_cli("run", tiny, "--link", "plugin:overtaking", *common,
                                    "--out", str(tmp_path / "b"), paths=dists["bad"]),
                          "link plugin 'overtaking' (bad-plugins 0.9): a message arrived at",
                          "a link keeps FIFO order within a flow")


@pytest.mark.slow
def test_a_descriptor_going_wrong_inside_a_run_is_one_line(dists, cache, tmp_path):
    built = mrsim_cli("vocab", "build", "--descriptor", "wide", "--views-per-image", "1",
                      "--depth", "2", paths=dists["bad"], env=cache)
    assert built.returncode == 0, built.stderr
    proc = mrsim_cli("run", str(ROOT / "scenarios" / "tiny.yaml"), "--descriptor", "wide",
                     "--set", "duration_s=3", "--workers", "2", "--quiet", "--out",
                     str(tmp_path / "run"), paths=dists["bad"], env={**cache, "BAD_PLUGINS_WIDE": "1"})
    assert_one_line_error(proc, "descriptor plugin 'wide' (bad-plugins 0.9): returned descriptors "
                                "of shape (", "its wire size bits=64 binary=True means (")


def test_link_replay_and_parse_take_a_plugin(dists, tmp_path, monkeypatch, capsys):
    from mrsim.cli import main

    for path in dists["good"]:
        monkeypatch.syspath_prepend(str(path))
    trace = tmp_path / "sends.csv"
    trace.write_text("t_send_s,size_bytes\n0,1000\n0,1000\n0.5,200\n")
    spec = "plugin:toy-radio:rate_kbps=64;latency_ms=0;loss=0"
    assert main(["link", "replay", "--link", spec, str(trace)]) == 0
    rows = capsys.readouterr().out.splitlines()[1:]  # 1042 wire bytes each at 64 kbit/s
    assert [float(r.split(",")[2]) for r in rows] == pytest.approx(
        [1042 * 8 / 64e3, 2 * 1042 * 8 / 64e3, 0.5 + 242 * 8 / 64e3])
    assert main(["link", "parse", spec]) == 0
    assert '"package": "mrsim-plugin-example 0.1.0"' in capsys.readouterr().out
