"""Feature extraction settings: corner spacing, and cache keys that keep old entries valid."""

from __future__ import annotations

import dataclasses

import pytest

from mrsim.config.scenario import FeatureSpec


def test_the_default_corner_spacing_is_the_detectors():
    from descriptors.corners import DEFAULT_MIN_DISTANCE_PX

    assert FeatureSpec().min_distance_px == DEFAULT_MIN_DISTANCE_PX


@pytest.fixture(scope="module")
def mh01():
    from mrsim.data.sources import open_source

    return open_source("synthetic:MH_01")


def test_denser_corners_give_more_features_and_their_own_cache_entries(mh01):
    from descriptors import default_registry
    from mrsim.robot.features import FeatureCamera, FeatureStore, extract_features

    spec = FeatureSpec(window=1000, extra=3000)
    dense = dataclasses.replace(spec, min_distance_px=3.0)
    camera, brief = FeatureCamera(mh01), default_registry().make("brief256")
    n_default = len(extract_features(mh01, camera, 100, brief, spec).keypoints_xy)
    n_dense = len(extract_features(mh01, camera, 100, brief, dense).keypoints_xy)
    assert n_dense > 1.5 * n_default
    key = FeatureStore(mh01, "brief256", spec)._key(100)
    assert "min_distance_px" not in key  # entries cached before the setting existed still match
    assert FeatureStore(mh01, "brief256", dense)._key(100) == {**key, "min_distance_px": 3.0}


def test_identity_is_worked_out_once_and_handed_out_fresh():
    from mrsim.data.synth import make_sequence
    from mrsim.robot.features import FeatureStore

    store = FeatureStore(make_sequence("MH_01", seed=0, duration_s=1.0), "brief256", FeatureSpec())
    first = store.identity()
    first["desc"] = "changed by a caller"
    assert store.identity()["desc"] == "brief256"
    assert store._key(3) == {**store.identity(), "t_ns": int(store.sequence.frame_t_ns[3]),
                             "pose": store._pose_token(3)}


def test_the_key_template_gives_the_keys_own_text():
    from mrsim.cache import key_text
    from mrsim.data.synth import make_sequence
    from mrsim.robot.features import FeatureStore

    seq = make_sequence("MH_02", seed=1, duration_s=2.0)
    for spec in (FeatureSpec(), FeatureSpec(window=90, extra=40, min_distance_px=5.0)):
        store = FeatureStore(seq, "student64", spec)
        for i in (0, 7, len(seq.frame_t_ns) - 1):
            assert store._key_text(i) == key_text(store._key(i))
