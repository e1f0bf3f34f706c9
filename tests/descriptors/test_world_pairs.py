"""mrsim.data.synth.patch_pairs: multi-view patch pairs recorded in the procedural training hall
(the only bridge between mrsim's world and the descriptors' training), and how the ablation
driver takes them."""

import dataclasses

import numpy as np
import pytest

from mrsim.data.synth import patch_pairs as pp


def test_look_rotation_axes():
    R = pp.look_rotation(0.0, 0.0, 0.0)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 2], [1, 0, 0], atol=1e-12)  # looks along +x
    np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-12)  # image y is world down


def test_old_import_path_still_works():
    from mrsim.data.synth.patch_pairs import correspondences, world_patch_pairs

    assert correspondences is pp.correspondences and world_patch_pairs is pp.world_patch_pairs


def test_correspondences_on_a_plane_with_occlusion_and_a_depth_edge():
    K = np.array([[100.0, 0, 64], [0, 100.0, 48], [0, 0, 1]])
    T1 = np.eye(4)
    T2 = np.eye(4)
    T2[0, 3] = 0.5  # camera 2 is 0.5 m to the right
    depth1 = np.full((96, 128), 5.0, np.float32)  # a wall 5 m ahead
    depth1[:, 100:] = 2.0  # a box in view 1 whose edge is at column 100
    depth2 = np.full((96, 128), 5.0, np.float32)
    depth2[:, :40] = 1.0  # something near hides the left part in view 2
    depth2[:4, :] = np.nan  # nothing seen at the top
    corners = np.array([[64.0, 48.0], [90.0, 30.0], [40.0, 60.0], [100.0, 50.0], [70.0, 2.0]])
    idx, X2 = pp.correspondences(K, T1, T2, corners, depth1, depth2)
    # the third lands on the occluder, the fourth sits on the depth edge, the fifth sees nothing
    assert idx.tolist() == [0, 1]
    uv2 = (X2 @ K.T)[:, :2] / X2[:, 2:]
    # x shifts by -f * b / z = -100 * 0.5 / 5 = -10 px
    np.testing.assert_allclose(uv2, [[54.0, 48.0], [80.0, 30.0]], atol=1e-9)


def test_raw_projection_inverts_undistortion():
    camera = pp.training_camera()
    assert camera.is_distorted and camera.width_px == 752  # EuRoC cam0 with its lens
    rng = np.random.default_rng(2)
    raw = np.column_stack([rng.uniform(20, 730, 50), rng.uniform(20, 460, 50)])
    und = pp.undistort_px(camera, raw)
    rays = np.column_stack([und, np.ones(len(und))]) @ np.linalg.inv(camera.K).T
    np.testing.assert_allclose(pp.project_raw(camera, rays * 3.0), raw, atol=1e-3)
    assert np.abs(und - raw).max() > 5  # the lens moves the corners far from the centre


def test_training_hall_is_never_the_test_world(monkeypatch):
    from mrsim.data.synth import world

    asked = []

    def fake_build_world(seed, recipe="glyph"):
        asked.append((seed, recipe))
        raise RuntimeError("stop here")

    monkeypatch.setattr(world, "build_world", fake_build_world)
    with pytest.raises(RuntimeError, match="stop here"):
        pp.world_patch_pairs(10, seed=0)
    assert asked == [(world.WORLD_SEED + pp.TRAINING_WORLD_SEED_OFFSET, "hall-procedural")]
    assert "hall-procedural" in world.RECIPES and pp.TRAINING_WORLD_SEED_OFFSET != 0


def test_saved_pairs_load_in_the_ablation(tmp_path):
    from descriptors.ablation import load_world_pairs, world_pairs_for
    from descriptors.config import CONFIG_DIR, load_train_config
    from descriptors.errors import DescriptorError
    from descriptors.patchdata import PatchPairs

    rng = np.random.default_rng(0)
    pairs = PatchPairs(rng.integers(0, 256, (30, 32, 32), dtype=np.uint8),
                       rng.integers(0, 256, (30, 32, 32), dtype=np.uint8), np.arange(30) * 7)
    path = tmp_path / "pairs.npz"
    pp.save_pairs(pairs, path, {"seed": 0})
    loaded = load_world_pairs(path)
    np.testing.assert_array_equal(loaded.positives, pairs.positives)
    np.testing.assert_array_equal(loaded.point_ids, pairs.point_ids)
    cfg = load_train_config(CONFIG_DIR / "ablation" / "student64-basic.yaml")
    assert world_pairs_for(cfg, loaded) is None  # the config asks for none
    wants = dataclasses.replace(cfg, synthetic_world_pairs=20)
    assert len(world_pairs_for(wants, loaded)) == 20
    with pytest.raises(DescriptorError, match="synthetic_world_pairs = 20 needs --world-pairs"):
        world_pairs_for(wants, None)
    with pytest.raises(DescriptorError, match="holds only 30 pairs"):
        world_pairs_for(dataclasses.replace(cfg, synthetic_world_pairs=40), loaded)


def test_ablation_cli_missing_world_pairs_is_one_line(tmp_path, capsys):
    from descriptors.ablation import cli

    missing = tmp_path / "none.npz"
    config = "descriptors/configs/ablation/student64-basic.yaml"
    assert cli(["--config", config, "--root", str(tmp_path), "--world-pairs", str(missing)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(missing) in err and "not found" in err


def test_teacher_codes_key_follows_the_extra_pairs(tmp_path):
    from descriptors.config import CONFIG_DIR, load_train_config
    from descriptors.patchdata import PatchPairs
    from descriptors.train import training_pairs

    cfg = load_train_config(CONFIG_DIR / "student64-nodistill.yaml").quick()

    def extra(seed):
        r = np.random.default_rng(seed)
        return PatchPairs(r.integers(0, 256, (5, 32, 32), dtype=np.uint8),
                          r.integers(0, 256, (5, 32, 32), dtype=np.uint8), np.arange(5))

    base, _, key0 = training_pairs(cfg, tmp_path)
    with_a, _, key_a = training_pairs(cfg, tmp_path, extra(1))
    _, _, key_b = training_pairs(cfg, tmp_path, extra(2))
    assert len(with_a) == len(base) + 5 and len({key0, key_a, key_b}) == 3


@pytest.mark.slow
def test_world_patch_pairs_are_consistent(tmp_path, monkeypatch):
    monkeypatch.setenv("MRSIM_CACHE", str(tmp_path))
    pairs = pp.world_patch_pairs(300, seed=0)
    assert len(pairs) == 300 and pairs.anchors.shape == (300, 32, 32)
    assert len(np.unique(pairs.point_ids)) == 300
    # matching patches resemble each other more than random ones do
    same = np.abs(pairs.anchors.astype(int) - pairs.positives.astype(int)).mean()
    other = np.abs(pairs.anchors.astype(int) - np.roll(pairs.positives, 1, axis=0).astype(int)).mean()
    assert same < 0.7 * other
    again = pp.world_patch_pairs(300, seed=0)  # from the cache, identical
    np.testing.assert_array_equal(again.anchors, pairs.anchors)
