import numpy as np
import pytest

torch = pytest.importorskip("torch")

from descriptors import DescriptorError, DescriptorRegistry, detect_corners  # noqa: E402
from descriptors.cnn import load_cnn_descriptor, pack_signs  # noqa: E402
from descriptors.inference import FrnTlu, fold_batchnorm, fuse_frn_tlu  # noqa: E402
from descriptors.nets import build_net, count_parameters  # noqa: E402
from descriptors.weights import WeightsInfo, load_weights, save_weights  # noqa: E402


@pytest.mark.parametrize("arch, dims, paper", [("hardnet", 64, 810_272), ("hynet", 64, 812_067)])
def test_baseline_parameter_counts_match_the_paper(arch, dims, paper):
    assert count_parameters(build_net(arch, dims)) == paper


def test_student_is_at_most_three_quarters_of_hardnet64():
    student = count_parameters(build_net("student", 64))
    assert student <= 0.75 * count_parameters(build_net("hardnet", 64))


@pytest.mark.parametrize("arch, dims", [("hynet", 128), ("hardnet", 64), ("sosnet", 128), ("student", 64)])
def test_output_shape_and_unit_norm(arch, dims):
    net = build_net(arch, dims).eval()
    out = net(torch.rand(3, 1, 32, 32) * 255)
    assert out.shape == (3, dims)
    np.testing.assert_allclose(out.norm(dim=1).detach().numpy(), 1.0, atol=1e-5)


def test_wrong_patch_shape_names_the_expected_shape():
    net = build_net("student", 64)
    with pytest.raises(DescriptorError, match=r"\(B, 1, 32, 32\)"):
        net(torch.zeros(2, 1, 64, 64))
    with pytest.raises(DescriptorError, match="unknown architecture 'studnet'.*did you mean 'student'"):
        build_net("studnet", 64)


@pytest.mark.parametrize("arch", ["student", "hardnet"])
def test_fold_batchnorm_keeps_outputs(arch):
    net = build_net(arch, 64)
    net.train()
    for _ in range(3):  # give BatchNorm non-trivial running statistics
        net(torch.rand(16, 1, 32, 32) * 255)
    net.eval()
    x = torch.rand(5, 1, 32, 32) * 255
    with torch.no_grad():
        torch.testing.assert_close(fold_batchnorm(net)(x), net(x), atol=1e-5, rtol=1e-4)


def test_pack_signs_convention():
    r = np.array([[0.5, -0.1, 0.0, 2.0, -1.0, 1.0, 1.0, -3.0]])
    assert pack_signs(r).tolist() == [[0b10010110]]  # R <= 0 -> bit 0 (B = -1)


def _saved(tmp_path, arch="student", dims=64, name="tiny64"):
    net = build_net(arch, dims).eval()
    path = tmp_path / f"{name}.pt"
    save_weights(path, net, WeightsInfo(name, arch, dims, 32.0, {"steps": 0}))
    return path, net


def test_weights_round_trip(tmp_path):
    path, net = _saved(tmp_path)
    loaded, info = load_weights(path)
    assert (info.name, info.arch, info.descriptor_dims, info.support_px) == ("tiny64", "student", 64, 32.0)
    for k, v in net.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[k], v)


def test_missing_and_corrupt_weights_name_the_file(tmp_path):
    missing = tmp_path / "nothing.pt"
    with pytest.raises(DescriptorError, match="nothing.pt"):
        load_weights(missing)
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a torch file at all")
    with pytest.raises(DescriptorError, match="corrupt.pt is corrupt"):
        load_weights(corrupt)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(DescriptorError, match="foreign.pt is not a descriptors weights file"):
        load_weights(foreign)
    path, _ = _saved(tmp_path)
    blob = torch.load(path, weights_only=True)
    blob["arch"] = "hardnet"
    torch.save(blob, tmp_path / "mismatch.pt")
    with pytest.raises(DescriptorError, match="mismatch.pt does not fit architecture 'hardnet'"):
        load_weights(tmp_path / "mismatch.pt")


def test_weights_refuse_pickled_code(tmp_path):
    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    path = tmp_path / "evil.pt"
    torch.save({"format": "descriptors-weights", "payload": Evil()}, path)
    with pytest.raises(DescriptorError, match="evil.pt is corrupt"):
        load_weights(path)


def test_cnn_descriptor_contract(tmp_path, image):
    path, _ = _saved(tmp_path)
    reg = DescriptorRegistry()
    reg.register("tiny64", lambda: load_cnn_descriptor(path, binary=True), bits=64, binary=True)
    reg.register("tiny64f", lambda: load_cnn_descriptor(path, binary=False), bits=64 * 32, binary=False)
    kp = detect_corners(image, 80)
    kept, desc = reg.make("tiny64").compute(image, kp)
    np.testing.assert_array_equal(kept, np.arange(len(kp)))
    assert desc.dtype == np.uint8 and desc.shape == (len(kp), 8)
    kept_f, real = reg.make("tiny64f").compute(image, kp)
    assert real.dtype == np.float32 and real.shape == (len(kp), 64)
    np.testing.assert_array_equal(pack_signs(real), desc)
    _, again = reg.make("tiny64").compute(image.copy(), kp.copy())
    np.testing.assert_array_equal(again, desc)
    kept_e, desc_e = reg.make("tiny64").compute(image, np.empty((0, 2), np.float32))
    assert kept_e.shape == (0,) and desc_e.shape == (0, 8)
    h, w = image.shape
    kept_b, _ = reg.make("tiny64").compute(image, np.array([[2, 2], [w / 2, h / 2]], np.float32))
    assert kept_b.tolist() == [1]


def test_cnn_descriptor_missing_weights(tmp_path):
    with pytest.raises(DescriptorError, match="absent.pt"):
        load_cnn_descriptor(tmp_path / "absent.pt", binary=True)


def test_fuse_frn_tlu_keeps_outputs():
    net = build_net("hynet", 64)
    with torch.no_grad():  # non-trivial FRN affine parameters and TLU thresholds
        for name, p in net.named_parameters():
            if name.endswith(("weight", "bias", "tau")) and p.ndim == 4 and p.shape[2:] == (1, 1):
                p.copy_(torch.randn_like(p) * 0.5 + (1.0 if name.endswith("weight") else 0.0))
    net.eval()
    fused = fuse_frn_tlu(net)
    assert sum(isinstance(m, FrnTlu) for m in fused.modules()) == 7  # the input + 6 convs
    x = torch.rand(9, 1, 32, 32) * 255
    with torch.no_grad():
        torch.testing.assert_close(fused(x), net(x), atol=1e-5, rtol=1e-4)
    assert not any(isinstance(m, FrnTlu) for m in net.modules())  # the original is untouched


def test_describe_patches_independent_of_batch_size(monkeypatch):
    import numpy as np

    from descriptors import cnn

    net = fuse_frn_tlu(fold_batchnorm(build_net("hynet", 64)))
    patches = np.random.default_rng(3).integers(0, 256, (150, 32, 32), dtype=np.uint8)
    whole = cnn.describe_patches(net, patches)
    monkeypatch.setattr(cnn, "BATCH_PATCHES", 16)
    np.testing.assert_allclose(cnn.describe_patches(net, patches), whole, atol=1e-5)
