"""mrsim.atomic, the one atomic-write helper, and the writers that now use it."""

from __future__ import annotations

import pytest

from mrsim.atomic import atomic_path, atomic_write, atomic_write_text


def _names(folder):
    return sorted(p.name for p in folder.iterdir())


def test_a_failed_write_leaves_the_old_file_and_no_temp_file(tmp_path):
    target = tmp_path / "a.txt"
    atomic_write_text(target, "old\n")

    def boom(f):
        f.write("half")
        raise KeyboardInterrupt  # Ctrl-C in the middle

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, boom, text=True)
    assert target.read_text() == "old\n" and _names(tmp_path) == ["a.txt"]


def test_files_are_0644_and_atomic_path_keeps_the_suffix(tmp_path):
    with atomic_path(tmp_path / "sub" / "fig.png") as tmp:
        assert tmp.suffix == ".png" and tmp.parent == tmp_path / "sub"
        tmp.write_bytes(b"x")
    assert (tmp_path / "sub" / "fig.png").stat().st_mode & 0o777 == 0o644
    atomic_write_text(tmp_path / "t.txt", "a\n")
    assert (tmp_path / "t.txt").stat().st_mode & 0o777 == 0o644
    with pytest.raises(ValueError), atomic_path(tmp_path / "sub" / "gone.png") as tmp:
        tmp.write_bytes(b"half")
        raise ValueError
    assert _names(tmp_path / "sub") == ["fig.png"]


def test_descriptor_csv_is_0644_and_a_failure_leaves_nothing_behind(tmp_path):
    from mrsim.cli.descriptors import _write_csv

    path = tmp_path / "bench.csv"
    _write_csv(path, [{"name": "brief256", "ms": 1.23456789}], ("name", "ms"))
    assert path.read_bytes() == b"name,ms\r\nbrief256,1.23457\r\n"
    assert path.stat().st_mode & 0o777 == 0o644

    class Bad(dict):
        def items(self):
            raise RuntimeError("a row that cannot be written")

    with pytest.raises(RuntimeError):
        _write_csv(path, [{"name": "x", "ms": 1.0}, Bad()], ("name", "ms"))
    assert _names(tmp_path) == ["bench.csv"]
    assert path.read_bytes() == b"name,ms\r\nbrief256,1.23457\r\n"
