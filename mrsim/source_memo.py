"""Sequences and feature stores kept open across the runs of one process (a sweep worker).

A sweep worker runs many scenarios over the same few sources. Opening a synthetic sequence
(its flight, IMU and ground truth), digesting its poses for the feature-cache keys and reading
every keyframe's features back from the disk cache cost a small run (``scenarios/tiny.yaml``)
about a quarter of its CPU time, the same work each run. :class:`SourceMemo` keeps them:
:func:`mrsim.runner.run_scenario` uses it when given one (``sources=``), and the sweep's
workers give theirs (:func:`mrsim.experiments.tasks.scenario_runner`).

Results are identical to a fresh open: a synthetic sequence is deterministic in its spec
(source, seed, appearance), and remembered features are handed out as fresh copies (callers
may modify what they get, as with the disk cache). Only synthetic sources are kept: an ASL
folder or a bag on disk may change between runs. A descriptor's weights digest is part of a
store's key, so retrained weights never meet features remembered from the old ones. The
memory is bounded: at most ``max_sequences`` sequences (least recently used go first, with
their stores) and ``max_feature_bytes`` of remembered features (beyond that, features are read
from the disk cache as usual).
"""

from __future__ import annotations

from collections import OrderedDict

from mrsim.robot.features import FeatureStore, FrameFeatures, weights_token

MAX_SEQUENCES = 8
MAX_FEATURE_BYTES = 256 * 2**20


class _Budget:
    """Bytes of remembered features, shared by one memo's stores."""

    def __init__(self, limit: int):
        self.limit, self.used = int(limit), 0

    def take(self, n: int) -> bool:
        if self.used + n > self.limit:
            return False
        self.used += n
        return True


class MemoFeatureStore(FeatureStore):
    """A :class:`FeatureStore` that also remembers the features it read or extracted."""

    def __init__(self, *args, budget: _Budget, **kwargs):
        super().__init__(*args, **kwargs)
        self._budget = budget
        self._memo: dict[int, FrameFeatures] = {}

    def get(self, index: int) -> FrameFeatures:
        kept = self._memo.get(index)
        if kept is None:
            kept = super().get(index)
            arrays = (kept.keypoints_xy, kept.depth_m, kept.descriptors)
            if self._budget.take(sum(a.nbytes for a in arrays)):
                self._memo[index] = FrameFeatures(*(a.copy() for a in arrays), kept.n_window)
            return kept
        return FrameFeatures(kept.keypoints_xy.copy(), kept.depth_m.copy(),
                             kept.descriptors.copy(), kept.n_window)

    def is_cached(self, index: int) -> bool:
        return index in self._memo or super().is_cached(index)


def _sequence_key(robot, base_dir, seed: int, appearance: str | None) -> tuple | None:
    source = str(robot.source).strip()
    if not source.startswith("synthetic:"):
        return None
    return (source, repr(robot.ground_truth), repr(getattr(robot, "calibration", None)),
            repr(getattr(robot, "topics", None)), str(base_dir), int(seed), appearance)


class SourceMemo:
    """Opened sequences and their feature stores, reused by later runs in this process."""

    def __init__(self, max_sequences: int = MAX_SEQUENCES,
                 max_feature_bytes: int = MAX_FEATURE_BYTES):
        self.max_sequences = int(max_sequences)
        self._budget = _Budget(max_feature_bytes)
        self._sequences: OrderedDict[tuple, object] = OrderedDict()
        self._keys: dict[int, tuple] = {}  # id(sequence) -> its key, for the sequences kept
        self._stores: dict[tuple, MemoFeatureStore] = {}

    def sequence(self, robot, *, base_dir=None, seed: int = 0, appearance: str | None = None):
        """The robot's sequence (:func:`mrsim.data.sources.open_robot_source`), kept when
        synthetic."""
        from mrsim.data.sources import open_robot_source

        key = _sequence_key(robot, base_dir, seed, appearance)
        if key is not None and key in self._sequences:
            self._sequences.move_to_end(key)
            return self._sequences[key]
        seq = open_robot_source(robot, base_dir=base_dir, seed=seed, appearance=appearance)
        if key is not None:
            self._sequences[key] = seq
            self._keys[id(seq)] = key
            while len(self._sequences) > self.max_sequences:
                self._forget(*self._sequences.popitem(last=False))
        return seq

    def _forget(self, key: tuple, seq) -> None:
        self._keys.pop(id(seq), None)
        for store_key in [k for k in self._stores if k[0] == key]:
            store = self._stores.pop(store_key)
            self._budget.used -= sum(a.nbytes for f in store._memo.values()
                                     for a in (f.keypoints_xy, f.depth_m, f.descriptors))

    def store(self, sequence, descriptor_name: str, spec) -> FeatureStore:
        """The feature store of ``sequence`` (one this memo opened: kept; another: a fresh
        :class:`FeatureStore`)."""
        seq_key = self._keys.get(id(sequence))
        if seq_key is None:
            return FeatureStore(sequence, descriptor_name, spec)
        key = (seq_key, descriptor_name, spec, weights_token(descriptor_name))
        store = self._stores.get(key)
        if store is None:
            store = self._stores[key] = MemoFeatureStore(sequence, descriptor_name, spec,
                                                         budget=self._budget)
        return store
