"""The stand-in flights' sampled states are read back from the disk cache bit for bit."""

import numpy as np

from mrsim.data.synth import flight_states as fs
from mrsim.data.synth.sequence import IMU_RATE_HZ, T0_NS, make_sequence


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        a[k].dtype == b[k].dtype and a[k].shape == b[k].shape and a[k].tobytes() == b[k].tobytes()
        for k in a)


def test_a_cached_flight_is_the_computed_one_and_is_not_computed_again(tmp_path, monkeypatch):
    monkeypatch.setenv("MRSIM_CACHE", str(tmp_path))
    fresh = fs.compute_flight_arrays("MH_02", 1, T0_NS, IMU_RATE_HZ)
    assert _same(fs.flight_arrays("MH_02", 1, T0_NS, IMU_RATE_HZ), fresh)  # computed, stored
    assert len(list((tmp_path / "flights").rglob("*.arr"))) == 1

    def no_compute(*_a, **_k):
        raise AssertionError("computed again on a warm cache")

    monkeypatch.setattr(fs, "compute_flight_arrays", no_compute)
    warm = fs.flight_arrays("MH_02", 1, T0_NS, IMU_RATE_HZ)
    assert _same(warm, fresh)
    warm["positions"][0] = 1e9  # a private copy: the next reader is unaffected
    assert _same(fs.flight_arrays("MH_02", 1, T0_NS, IMU_RATE_HZ), fresh)


def test_sequences_from_a_warm_cache_equal_cold_ones(tmp_path, monkeypatch):
    monkeypatch.setenv("MRSIM_CACHE", str(tmp_path))
    cold = make_sequence("MH_01", seed=2, duration_s=12.5)
    warm = make_sequence("MH_01", seed=2, duration_s=12.5)
    for a, b in ((cold.ground_truth, warm.ground_truth), (cold.imu, warm.imu)):
        for name, x in vars(a).items():
            if isinstance(x, np.ndarray):
                assert x.tobytes() == getattr(b, name).tobytes(), name
    assert cold.imu.t_ns is not cold.ground_truth.t_ns
    assert np.array_equal(cold.frame_t_ns, warm.frame_t_ns)


def test_a_corrupt_entry_is_recomputed(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MRSIM_CACHE", str(tmp_path))
    first = fs.flight_arrays("MH_01", 0, T0_NS, IMU_RATE_HZ)
    (entry,) = (tmp_path / "flights").rglob("*.arr")
    blob = bytearray(entry.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    entry.write_bytes(bytes(blob))
    assert _same(fs.flight_arrays("MH_01", 0, T0_NS, IMU_RATE_HZ), first)
    assert "corrupt" in capsys.readouterr().err


def test_the_key_names_seed_plan_and_code():
    k0, k1 = fs._key("MH_01", 0, T0_NS, IMU_RATE_HZ), fs._key("MH_01", 1, T0_NS, IMU_RATE_HZ)
    assert k0 != k1 and k0 != fs._key("MH_02", 0, T0_NS, IMU_RATE_HZ)
    assert k0["code"] == fs.code_token() and len(k0["code"]) == 16
    assert k0["plan"] == repr(fs.PLANS["MH_01"])


def test_an_unwritable_cache_only_means_computing(tmp_path, monkeypatch):
    from mrsim.cache import ArrayCache, CacheError

    def refuse(self, key, arrays):
        raise CacheError("MRSIM_CACHE: cannot write")

    monkeypatch.setenv("MRSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(ArrayCache, "put", refuse)
    got = fs.flight_arrays("MH_01", 0, T0_NS, IMU_RATE_HZ)
    assert _same(got, fs.compute_flight_arrays("MH_01", 0, T0_NS, IMU_RATE_HZ))
