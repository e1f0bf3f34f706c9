import os

import numpy as np
import pytest

from mrsim.cache import ArrayCache


def test_roundtrip_and_key_check(tmp_path):
    c = ArrayCache("x", root=tmp_path)
    key = {"a": 1, "b": "two"}
    assert c.get(key) is None
    c.put(key, {"v": np.arange(5)})
    np.testing.assert_array_equal(c.get(key)["v"], np.arange(5))
    assert c.get({"a": 2, "b": "two"}) is None


def test_interrupted_write_leaves_no_entry(tmp_path, monkeypatch):
    c = ArrayCache("x", root=tmp_path)

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr("mrsim.cache.pack_arrays", boom)
    with pytest.raises(KeyboardInterrupt):
        c.put({"k": 1}, {"v": np.zeros(3)})
    leftovers = [f for _, _, files in os.walk(tmp_path) for f in files]
    assert leftovers == []
    assert c.get({"k": 1}) is None


def test_corrupt_entry_reads_as_missing(tmp_path):
    c = ArrayCache("x", root=tmp_path)
    c.put({"k": 1}, {"v": np.zeros(3)})
    p = c.path({"k": 1})
    p.write_bytes(p.read_bytes()[:40])
    assert c.get({"k": 1}) is None
    c.put({"k": 1}, {"v": np.ones(3)})
    np.testing.assert_array_equal(c.get({"k": 1})["v"], np.ones(3))


def test_bit_flip_reads_as_missing(tmp_path):
    c = ArrayCache("x", root=tmp_path)
    c.put({"k": 1}, {"v": np.arange(100, dtype=np.float32)})
    p = c.path({"k": 1})
    raw = bytearray(p.read_bytes())
    raw[-20] ^= 0x01  # inside the array data
    p.write_bytes(bytes(raw))
    assert c.get({"k": 1}) is None


def test_dtypes_shapes_and_writable(tmp_path):
    c = ArrayCache("x", root=tmp_path)
    arrays = {"a": np.arange(12, dtype=np.uint8).reshape(3, 4), "b": np.array(7),
              "c": np.zeros((0, 32), np.float32), "d": np.array("text")}
    c.put({"k": 2}, arrays)
    got = c.get({"k": 2})
    assert set(got) == set(arrays)
    for k, v in arrays.items():
        assert got[k].dtype == v.dtype and got[k].shape == v.shape
        np.testing.assert_array_equal(got[k], v)
    got["a"][0, 0] = 99  # callers get private, writable arrays
    assert c.get({"k": 2})["a"][0, 0] == 0


def test_legacy_npz_entry_is_migrated(tmp_path):
    c = ArrayCache("x", root=tmp_path)
    key = {"k": 3}
    legacy = c.path(key).with_suffix(".npz")
    legacy.parent.mkdir(parents=True)
    import json
    np.savez(legacy, __key__=np.array(json.dumps(key, sort_keys=True)), v=np.arange(4))
    np.testing.assert_array_equal(c.get(key)["v"], np.arange(4))
    assert not legacy.exists() and c.path(key).exists()
    np.testing.assert_array_equal(c.get(key)["v"], np.arange(4))


def test_a_cache_folder_that_cannot_be_written_is_one_line(tmp_path, monkeypatch):
    from mrsim.cache import CacheError, check_writable
    from mrsim.errors import MrsimError

    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("MRSIM_CACHE", str(blocker / "cache"))  # root may write anywhere else
    with pytest.raises(CacheError) as err:
        check_writable()
    text = str(err.value)
    assert isinstance(err.value, MrsimError) and "\n" not in text
    assert str(blocker / "cache") in text and "MRSIM_CACHE" in text and "writable" in text
    with pytest.raises(CacheError, match="cannot write the cache folder"):
        ArrayCache("features").put({"k": 1}, {"v": np.zeros(3)})
    assert ArrayCache("features").get({"k": 1}) is None  # reading an absent cache: a miss


def test_a_corrupt_entry_is_reported_in_one_line_and_recomputed(tmp_path, capsys):
    c = ArrayCache("x", root=tmp_path)
    c.put({"k": 1}, {"v": np.arange(6)})
    p = c.path({"k": 1})
    raw = bytearray(p.read_bytes())
    raw[-9] ^= 0x10
    p.write_bytes(bytes(raw))
    assert c.get({"k": 1}) is None
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and str(p) in lines[0] and "corrupt (checksum mismatch)" in lines[0]
    c.put({"k": 1}, {"v": np.arange(6)})
    np.testing.assert_array_equal(c.get({"k": 1})["v"], np.arange(6))
    assert capsys.readouterr().err == ""


def test_a_half_written_temporary_file_is_never_read(tmp_path):
    """What a crash mid-write leaves (a temp file beside the entry) is not an entry."""
    c = ArrayCache("x", root=tmp_path)
    key = {"k": 2}
    blob = __import__("mrsim.cache", fromlist=["pack_arrays"]).pack_arrays(key, {"v": np.ones(4)})
    p = c.path(key)
    p.parent.mkdir(parents=True)
    (p.parent / f".{p.name}.abcd.arr").write_bytes(blob[: len(blob) // 2])
    assert c.get(key) is None and not p.exists()


def test_arrays_read_back_do_not_overlap(tmp_path):
    """Arrays share the one buffer read for their entry (no copies), each its own bytes."""
    c = ArrayCache("x", root=tmp_path)
    c.put({"k": 3}, {"a": np.arange(5, dtype=np.int64), "b": np.arange(5, dtype=np.int64) + 10})
    got = c.get({"k": 3})
    got["a"][:] = -1
    assert got["b"].tolist() == [10, 11, 12, 13, 14]
    assert not np.shares_memory(got["a"], got["b"])
    assert c.get({"k": 3})["a"].tolist() == [0, 1, 2, 3, 4]


def test_arrays_read_back_are_aligned(tmp_path):
    """Arrays after an odd-sized one start at odd offsets of the entry's buffer: they come back
    aligned all the same (misaligned arrays make C extensions such as rerun's abort)."""
    c = ArrayCache("x", root=tmp_path)
    c.put({"k": 4}, {"a": np.arange(3, dtype=np.uint8), "b": np.arange(6.0).reshape(3, 2),
                     "c": np.arange(5, dtype=np.float32)})
    got = c.get({"k": 4})
    assert all(v.flags.aligned for v in got.values())
    assert got["b"].tolist() == [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]]
