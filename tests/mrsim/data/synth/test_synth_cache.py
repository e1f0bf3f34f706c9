"""The rendered-frame cache: round trip, verification on read, atomic writes, byte budget."""

from __future__ import annotations

import os

import numpy as np
import pytest

from mrsim.data.synth.cache import NAMESPACE, FrameCache, frame_cache_budget_bytes
from mrsim.errors import ConfigError

SHAPE = (48, 64)


def _frame(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, SHAPE, dtype=np.uint8)


def _entries(root):
    return sorted((root / NAMESPACE).rglob("*.frame"))


def test_round_trip_and_miss(tmp_path):
    cache = FrameCache(tmp_path, budget_bytes=10**8)
    img = _frame(0)
    assert cache.get({"frame": 1}, SHAPE) is None
    cache.put({"frame": 1}, img)
    np.testing.assert_array_equal(cache.get({"frame": 1}, SHAPE), img)
    assert cache.get({"frame": 2}, SHAPE) is None
    assert cache.get({"frame": 1}, (SHAPE[1], SHAPE[0])) is None  # wrong size: not this frame


@pytest.mark.parametrize("damage", ["flip", "truncate", "magic"])
def test_a_damaged_entry_is_a_miss_and_is_removed(tmp_path, damage, capsys):
    cache = FrameCache(tmp_path, budget_bytes=10**8)
    cache.put({"frame": 1}, _frame(1))
    (path,) = _entries(tmp_path)
    blob = bytearray(path.read_bytes())
    if damage == "flip":
        blob[len(blob) // 2] ^= 0xFF
    elif damage == "truncate":
        blob = blob[: len(blob) // 2]
    else:
        blob[:4] = b"XXXX"
    path.write_bytes(bytes(blob))
    assert cache.get({"frame": 1}, SHAPE) is None
    assert not path.exists()
    (line,) = capsys.readouterr().err.splitlines()  # reported in one line
    assert str(path) in line and "is corrupt" in line


def test_a_folder_that_cannot_be_written_is_one_line(tmp_path):
    from mrsim.cache import CacheError

    blocker = tmp_path / "a-file"
    blocker.write_text("")
    cache = FrameCache(blocker, budget_bytes=10**8)
    with pytest.raises(CacheError, match="cannot write the cache folder") as err:
        cache.put({"frame": 1}, _frame(1))
    assert "\n" not in str(err.value) and str(blocker) in str(err.value)
    assert cache.get({"frame": 1}, SHAPE) is None


def test_an_interrupted_write_leaves_no_entry(tmp_path, monkeypatch):
    cache = FrameCache(tmp_path, budget_bytes=10**8)

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        cache.put({"frame": 1}, _frame(1))
    monkeypatch.undo()
    assert cache.get({"frame": 1}, SHAPE) is None
    assert not [p for p in (tmp_path / NAMESPACE).rglob("*") if p.is_file()]


def test_the_cache_stays_under_its_byte_budget_dropping_the_oldest(tmp_path):
    one = FrameCache(tmp_path, budget_bytes=10**8)
    one.put({"frame": 0}, _frame(0))
    entry_bytes = _entries(tmp_path)[0].stat().st_size
    budget = int(entry_bytes * 4.5)
    cache = FrameCache(tmp_path, budget_bytes=budget)
    for i in range(1, 10):
        cache.put({"frame": i}, _frame(i))
        newest = cache.path({"frame": i})
        os.utime(newest, (1000 + i, 1000 + i))  # distinct ages, whatever the clock resolution
        total = sum(p.stat().st_size for p in _entries(tmp_path))
        assert total <= budget
    assert cache.get({"frame": 9}, SHAPE) is not None
    assert cache.get({"frame": 1}, SHAPE) is None


def test_budget_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("MRSIM_FRAME_CACHE_MB", "1.5")
    assert frame_cache_budget_bytes() == int(1.5 * 1024 * 1024)
    monkeypatch.setenv("MRSIM_FRAME_CACHE_MB", "0")
    off = FrameCache(tmp_path)
    off.put({"frame": 1}, _frame(1))
    assert not off.enabled and off.get({"frame": 1}, SHAPE) is None and not _entries(tmp_path)
    for bad in ("lots", "-3"):
        monkeypatch.setenv("MRSIM_FRAME_CACHE_MB", bad)
        with pytest.raises(ConfigError, match="MRSIM_FRAME_CACHE_MB"):
            frame_cache_budget_bytes()
