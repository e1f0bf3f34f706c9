"""Pool workers of the feature prefetch: each opens a sequence (and builds its descriptor)
once, however many tasks it gets, and extracts exactly what the in-process path extracts."""

from __future__ import annotations

import numpy as np
import pytest

from mrsim import prefetch
from mrsim.config.scenario import FeatureSpec, RobotSpec


@pytest.fixture
def fresh_worker(monkeypatch, tmp_path):
    monkeypatch.setenv("MRSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(prefetch, "_WORKER_STORES", {})
    opened = []
    import mrsim.data.sources as sources

    real = sources.open_robot_source

    def counting(robot, **kw):
        opened.append(robot.source)
        return real(robot, **kw)

    monkeypatch.setattr(sources, "open_robot_source", counting)
    return opened


def test_a_worker_opens_each_sequence_once_and_shares_its_descriptor(fresh_worker):
    spec = FeatureSpec(window=20, extra=30)
    mh1, mh2 = RobotSpec(name="a", source="synthetic:MH_01"), RobotSpec(name="b",
                                                                        source="synthetic:MH_02")
    tasks = [(mh1, None, 0, "easy", "brief256", spec, [3, 4]),
             (mh1, None, 0, "easy", "brief256", spec, [9]),
             (mh2, None, 0, "easy", "brief256", spec, [5])]
    assert [prefetch._worker(t) for t in tasks] == [2, 1, 1]
    assert fresh_worker == ["synthetic:MH_01", "synthetic:MH_02"]
    stores = list(prefetch._WORKER_STORES.values())
    assert len(stores) == 2 and stores[0].descriptor is stores[1].descriptor is not None
    # what the worker cached is what a store of its own computes
    from mrsim.data.synth import make_sequence
    from mrsim.robot.features import FeatureStore, extract_features

    seq = make_sequence("MH_01", seed=0, appearance="easy")
    own = FeatureStore(seq, "brief256", spec)
    assert own.is_cached(9) and not own.is_cached(10)
    got = own.get(9)
    again = extract_features(seq, own.camera, 9, stores[0].descriptor, spec)
    np.testing.assert_array_equal(got.descriptors, again.descriptors)
    np.testing.assert_array_equal(got.keypoints_xy, again.keypoints_xy)
