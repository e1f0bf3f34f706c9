"""Issue 12: teacher checks, converted real-data teachers, the training-data rule, real-frame
matching and the ablation's bookkeeping."""

import json

import numpy as np
import pytest

from descriptors import DescriptorError
from mrsim.cli import main

torch = pytest.importorskip("torch")


def _student_config(tmp_path, teacher: str):
    text = open("descriptors/configs/student64.yaml").read().replace("teacher: teacher128", f"teacher: {teacher}")
    config = tmp_path / "student.yaml"
    config.write_text(text)
    return config


def _train(config, work):
    return main(["descriptors", "train", "--config", str(config), "--quick", "--work-dir", str(work), "--no-progress"])


def test_missing_teacher_file_is_one_line(tmp_path, capsys):
    missing = tmp_path / "nowhere" / "teacher.pt"
    assert _train(_student_config(tmp_path, str(missing)), tmp_path / "w") == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    assert str(missing) in err and "not found" in err and "expected a descriptors weights file" in err
    assert "32x32 patches" in err


def test_teacher_of_another_input_size_is_one_line(tmp_path, capsys):
    from descriptors.nets import build_net
    from descriptors.weights import WeightsInfo, save_weights

    teacher = tmp_path / "wide.pt"
    save_weights(teacher, build_net("hynet", 128).eval(), WeightsInfo("wide", "hynet", 128, 48.0, {}))
    assert _train(_student_config(tmp_path, str(teacher)), tmp_path / "w") == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    assert str(teacher) in err and "48 px support" in err and "expected" in err and "32 px support" in err


def test_teacher_codes_are_unit_norm_and_cached(tmp_path):
    from descriptors.nets import TFeat
    from descriptors.patchdata import PatchPairs
    from descriptors.train import _teacher_codes

    rng = np.random.default_rng(0)
    pairs = PatchPairs(rng.integers(0, 256, (40, 32, 32), dtype=np.uint8),
                       rng.integers(0, 256, (40, 32, 32), dtype=np.uint8), np.arange(40))
    teacher_file = tmp_path / "t.pt"
    teacher_file.write_bytes(b"stands for the teacher's weights")
    lines = []
    a, p = _teacher_codes(TFeat().eval(), teacher_file, pairs, tmp_path, "k", 1, lines.append)
    np.testing.assert_allclose(torch.linalg.norm(a, dim=1).numpy(), 1.0, atol=1e-5)  # TFeat's raw tanh is not
    a2, _ = _teacher_codes(TFeat().eval(), teacher_file, pairs, tmp_path, "k", 1, lines.append)
    assert len(lines) == 1  # the second call read the cache
    np.testing.assert_array_equal(a.numpy(), a2.numpy())


def test_world_texture_images_never_train():
    from descriptors.patchdata import FORBIDDEN_IMAGES, TRAIN_IMAGES, PatchDataConfig

    assert not set(FORBIDDEN_IMAGES) & set(TRAIN_IMAGES)
    with pytest.raises(DescriptorError, match="motorcycle_left.*textures the simulator's world"):
        PatchDataConfig(images=("camera", "motorcycle_left"))


def test_fixed_width_nets_refuse_other_widths():
    from descriptors.nets import build_net

    with pytest.raises(DescriptorError, match="128-D only"):
        build_net("tfeat", 64)
    assert build_net("hardtfeat", 128)(torch.zeros(2, 1, 32, 32)).shape == (2, 128)


@pytest.mark.parametrize("name", ["tfeat128", "hardtfeat128"])
def test_converted_teachers_match_the_published_nets(shared_data, tmp_path, name):
    from descriptors.cnn import load_cnn_descriptor
    from descriptors.tfeat import EXTERNAL_MODELS, convert_external, load_hardtfeat, load_tfeat

    out = convert_external(name, shared_data, tmp_path)
    arch, relative, _, _ = EXTERNAL_MODELS[name]
    original = (load_tfeat if arch == "tfeat" else load_hardtfeat)(shared_data / relative)
    patches = np.random.default_rng(3).integers(0, 256, (20, 32, 32), dtype=np.uint8)
    with torch.no_grad():
        expected = original(torch.from_numpy(patches).unsqueeze(1).float()).numpy()
    np.testing.assert_allclose(load_cnn_descriptor(out, binary=False).describe_patches(patches), expected, atol=1e-5)
    card = out.with_suffix(".md").read_text()
    assert "MIT" in card and "Permission is hereby granted" in card and "Copyright (c) 2018" in card
    # the shipped file is this very conversion
    from descriptors.weights import WEIGHTS_DIR

    shipped = load_cnn_descriptor(WEIGHTS_DIR / f"{name}.pt", binary=False).describe_patches(patches)
    np.testing.assert_allclose(shipped, expected, atol=1e-5)


def test_sampson_distance_of_exact_and_shifted_matches():
    from descriptors.realpairs import _skew, sampson_px

    rng = np.random.default_rng(1)
    R, t = np.eye(3), np.array([-0.11, 0.0, 0.0])
    X = np.column_stack([rng.uniform(-2, 2, 50), rng.uniform(-1, 1, 50), rng.uniform(2, 8, 50)])
    x0 = X[:, :2] / X[:, 2:]
    X1 = X @ R.T + t
    x1 = X1[:, :2] / X1[:, 2:]
    E = _skew(t) @ R
    assert sampson_px(E, x0, x1, 458.0).max() < 1e-6
    shifted = x1 + np.array([0.0, 4.0 / 458.0])  # 4 px off the (horizontal) epipolar line
    np.testing.assert_allclose(sampson_px(E, x0, shifted, 458.0), 4.0 / np.sqrt(2), rtol=0.05)


def test_real_stereo_frames_rank_sensibly(shared_data):
    from descriptors import default_registry
    from descriptors.realpairs import evaluate_stereo, read_stereo_frames

    frames = read_stereo_frames(shared_data / "euroc_v101_micro", every=45)
    assert len(frames.pairs) == 3
    assert abs(np.linalg.norm(frames.T_c1_c0[:3, 3]) - 0.11) < 0.01  # the stereo baseline
    brief = evaluate_stereo(default_registry().make("brief256"), frames)
    assert brief["matches"] > 60 and brief["inliers"] > 0.6 * brief["matches"] and brief["precision"] > 0.7


def test_ablation_summary_is_mean_and_sample_std():
    from descriptors.ablation import METRICS, summarise

    rows = [{"run": f"arm-s{s}", "seed": s, **{k: float(s) for k in METRICS}} for s in (1, 2, 3)]
    stats = summarise(rows)["arm"]
    assert stats["seeds"] == [1, 2, 3]
    assert stats["graf_aligned_fpr95"] == {"mean": 2.0, "std": 1.0}


def test_snapshot_exports_the_last_checkpoint(tmp_path, capsys):
    config = tmp_path / "plain.yaml"
    config.write_text(open("descriptors/configs/student64-nodistill.yaml").read())
    args = ["descriptors", "train", "--config", str(config), "--quick", "--work-dir", str(tmp_path / "w")]
    assert main(args + ["--snapshot"]) == 1  # nothing trained yet
    assert "no checkpoint to export" in capsys.readouterr().err
    assert main(args + ["--no-progress"]) == 0
    out = tmp_path / "snap"
    assert main(args + ["--snapshot", "--weights-dir", str(out)]) == 0
    from descriptors.weights import load_weights

    _, info = load_weights(out / "student64-nodistill.pt")
    assert info.meta["steps"] == 3 and "Snapshot at step 3 of 3" in (out / "student64-nodistill.md").read_text()


def test_smooth_soft_sign_and_its_default():
    from descriptors.losses import SOFT_SIGN_EPS, LossWeights, binary_distillation_loss, soft_sign_eps

    x = torch.tensor([[0.125, -0.125, 0.0, 0.25]])
    np.testing.assert_allclose(soft_sign_eps(x, 0.0).numpy(), [[0.2, -0.2, 0.0, 1 / 3]], rtol=1e-5)  # eps = 1/2
    assert LossWeights().bin_soft_sign_eps == SOFT_SIGN_EPS  # the paper's constant stays the default
    g = torch.Generator().manual_seed(0)
    s = torch.nn.functional.normalize(torch.randn(16, 64, generator=g), dim=1).requires_grad_()
    t = torch.nn.functional.normalize(torch.randn(16, 128, generator=g), dim=1)
    grads = []
    for eps in (SOFT_SIGN_EPS, 0.0):
        (grad,) = torch.autograd.grad(binary_distillation_loss(s, s.detach().clone(), t, t, eps), s)
        grads.append(grad.abs())
    # the paper's eps concentrates the gradient on a few near-zero components; the smooth one does not
    assert grads[0].max() / grads[0].median() > 20 * grads[1].max() / grads[1].median()


def test_centred_codes_are_unit_norm_and_zero_mean_before_normalising():
    from descriptors.train import centred_codes

    g = torch.Generator().manual_seed(1)
    cone = torch.nn.functional.normalize(torch.randn(50, 8, generator=g) * 0.2 + 1.0, dim=1)
    a, p = centred_codes(cone[:25], cone[25:])
    np.testing.assert_allclose(torch.linalg.norm(a, dim=1).numpy(), 1.0, atol=1e-6)
    assert (torch.cat([a, p]) > 0).float().mean(0).min() > 0.1  # no bit stuck at one value


def test_new_options_leave_old_fingerprints_alone():
    from descriptors.config import CONFIG_DIR, config_fingerprint, load_train_config

    # the fingerprints of checkpoints written before teacher_centre / bin_soft_sign_eps existed
    assert config_fingerprint(load_train_config(CONFIG_DIR / "student64.yaml")) == "94fdc790c145d25d"
    cfg = load_train_config(CONFIG_DIR / "ablation" / "student64-distill-fixed-hardtfeat128.yaml")
    assert cfg.teacher_centre and cfg.loss_weights.bin_soft_sign_eps == 0.0


def test_ship_renames_a_run_and_keeps_the_old_weights_byte_for_byte(tmp_path):
    import json

    from descriptors.cnn import load_cnn_descriptor
    from descriptors.ship import keep_as, ship

    config = tmp_path / "run.yaml"
    config.write_text(open("descriptors/configs/student64-nodistill.yaml").read().replace(
        "name: student64-nodistill", "name: abl-run-s11"))
    assert _train(config, tmp_path / "w") == 0
    trained = tmp_path / "w" / "weights" / "abl-run-s11.pt"
    shipped_dir = tmp_path / "ship"
    shipped_dir.mkdir()
    old = shipped_dir / "model.pt"
    old.write_bytes(b"stands for the old shipped weights")
    (shipped_dir / "model.md").write_text("# model\n\nold card\n")
    kept = keep_as("model", "model-v1", "The weights shipped before.", shipped_dir)
    assert kept.read_bytes() == b"stands for the old shipped weights"
    assert kept.with_suffix(".md").read_text().startswith("# model-v1\n\nThe weights shipped before.")
    with pytest.raises(DescriptorError, match="never overwritten"):
        keep_as("model", "model-v1", "", shipped_dir)
    result = tmp_path / "result.json"
    result.write_text(json.dumps({"run": "abl-run-s11", "graf_aligned_fpr95": 12.5, "seed": 11}))
    out = ship(trained, "model", result=result, note="Chosen by the ablation.", weights_dir=shipped_dir)
    patches = np.random.default_rng(0).integers(0, 256, (8, 32, 32), dtype=np.uint8)
    np.testing.assert_array_equal(load_cnn_descriptor(out, binary=True).describe_patches(patches),
                                  load_cnn_descriptor(trained, binary=True).describe_patches(patches))
    card = out.with_suffix(".md").read_text()
    assert card.startswith("# model\n") and "trained as `abl-run-s11`" in card
    assert "| graf_aligned_fpr95 | 12.500 |" in card and "Chosen by the ablation." in card


def test_summary_only_reads_finished_runs_and_names_the_rest(tmp_path, capsys):
    from descriptors.ablation import METRICS, cli

    config = "descriptors/configs/ablation/student64-basic.yaml"
    for seed in (11, 13):
        (tmp_path / f"abl-basic-s{seed}").mkdir()
        row = {"run": f"abl-basic-s{seed}", "seed": seed, **{k: float(seed) for k in METRICS}}
        (tmp_path / f"abl-basic-s{seed}" / "result.json").write_text(json.dumps(row))
    out = tmp_path / "summary.json"
    args = ["--config", config, "--seeds", "11", "12", "13", "--root", str(tmp_path), "--summary-only"]
    assert cli(args + ["--summary", str(out)]) == 0
    arm = json.loads(out.read_text())["arms"]["abl-basic"]
    assert arm["seeds"] == [11, 13] and arm["euroc_inliers"]["mean"] == 12.0
    assert "not finished (left out): abl-basic-s12" in capsys.readouterr().err
    assert cli(args) == 1 and "--summary-only needs --summary" in capsys.readouterr().err
    assert cli(args[:-2] + [str(tmp_path / "none"), "--summary-only", "--summary", str(out)]) == 1
    assert "no finished run under" in capsys.readouterr().err
