"""descriptors.atomic: a failed write leaves the old file and no temp file; a good one is 0644."""

import os
import stat

import numpy as np
import pytest

from descriptors.atomic import atomic_path, atomic_write_text
from descriptors.weights import atomic_torch_save


def _mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


def test_text_write_is_complete_and_world_readable(tmp_path):
    target = tmp_path / "sub" / "card.md"
    atomic_write_text(target, "# name\n")
    assert target.read_text() == "# name\n"
    assert _mode(target) == 0o644
    assert [p.name for p in target.parent.iterdir()] == ["card.md"]


def test_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path):
    target = tmp_path / "pairs.npz"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_path(target, suffix=".npz") as tmp:
            np.savez(tmp, a=np.arange(3))
            raise RuntimeError("interrupted")
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["pairs.npz"]


def test_torch_save_goes_through_the_helper(tmp_path):
    torch = pytest.importorskip("torch")
    target = tmp_path / "w.pt"
    atomic_torch_save({"x": torch.zeros(2)}, target)
    assert _mode(target) == 0o644
    assert torch.load(target, weights_only=True)["x"].shape == (2,)
    assert [p.name for p in tmp_path.iterdir()] == ["w.pt"]
