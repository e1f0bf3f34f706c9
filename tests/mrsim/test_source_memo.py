"""mrsim.source_memo: sequences and feature stores a sweep worker keeps across runs."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from mrsim import load_scenario
from mrsim.cache import ArrayCache
from mrsim.runner import run_scenario
from mrsim.source_memo import MemoFeatureStore, SourceMemo, _sequence_key

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
from compare_runs import compare_dirs  # noqa: E402


def _tiny(seed: int = 0):
    return load_scenario(ROOT / "scenarios" / "tiny.yaml", {"duration_s": 3, "seed": seed})


def test_runs_through_one_memo_equal_fresh_runs_and_read_no_features_again(tmp_path,
                                                                           monkeypatch):
    for seed in (0, 3):
        run_scenario(_tiny(seed), tmp_path / f"fresh{seed}")
    memo = SourceMemo()
    run_scenario(_tiny(0), tmp_path / "memo0", sources=memo)
    reads = []
    real_get = ArrayCache.get

    def counting_get(self, key):
        if self.dir.name == "features":
            reads.append(key)
        return real_get(self, key)

    monkeypatch.setattr(ArrayCache, "get", counting_get)
    again = run_scenario(_tiny(3), tmp_path / "memo3", sources=memo)  # another run, same data
    assert reads == []  # every keyframe's features came from memory
    assert again.summary.robots[0].keyframes > 0
    for seed in (0, 3):
        assert compare_dirs(tmp_path / f"fresh{seed}", tmp_path / f"memo{seed}", 0.0) == []
    assert compare_dirs(tmp_path / "fresh0", tmp_path / "fresh3", 0.0) != []  # seeds matter


def test_remembered_features_are_handed_out_as_copies(tmp_path):
    sc = _tiny()
    memo = SourceMemo()
    seq = memo.sequence(sc.robots[0], base_dir=sc.base_dir, seed=sc.data_seed,
                        appearance=sc.world.appearance)
    assert memo.sequence(sc.robots[0], base_dir=sc.base_dir, seed=sc.data_seed,
                         appearance=sc.world.appearance) is seq
    store = memo.store(seq, sc.descriptor, sc.features)
    assert isinstance(store, MemoFeatureStore)
    assert memo.store(seq, sc.descriptor, sc.features) is store
    first = store.get(0)
    kept = first.descriptors.copy()
    first.descriptors[:] = 0  # a caller may modify what it gets
    first.keypoints_xy[:] = -1
    second = store.get(0)
    assert np.array_equal(second.descriptors, kept) and (second.keypoints_xy >= 0).all()
    assert store.is_cached(0)


def test_the_memo_is_bounded_and_keeps_only_synthetic_sources(tmp_path):
    sc = _tiny()
    memo = SourceMemo(max_sequences=1, max_feature_bytes=0)
    kw = dict(base_dir=sc.base_dir, seed=sc.data_seed, appearance=sc.world.appearance)
    a = memo.sequence(sc.robots[0], **kw)
    store = memo.store(a, sc.descriptor, sc.features)
    store.get(0)
    assert store._memo == {}  # no budget: read from the disk cache each time
    memo.sequence(sc.robots[1], **kw)  # the first sequence is forgotten
    assert memo.sequence(sc.robots[0], **kw) is not a
    assert memo.store(a, sc.descriptor, sc.features) is not store  # forgotten with it
    real = dataclasses.replace(sc.robots[0], source=str(tmp_path))  # an ASL folder: not kept
    assert _sequence_key(real, None, 0, None) is None
    assert _sequence_key(sc.robots[0], None, 0, None) != _sequence_key(sc.robots[0], None, 1, None)
