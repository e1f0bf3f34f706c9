"""Descriptor plugins: entry points (factory + wire size + kind), the checks around them, the
contract function, and TorchScript files."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from descriptors import Descriptor, DescriptorError, DescriptorRegistry
from descriptors.classical import BriefDescriptor
from descriptors.contract import check_descriptor
from descriptors.plugins import (
    GROUP,
    DescriptorPlugin,
    PluginEntry,
    find_entry_points,
    register_entry_points,
)
from descriptors.registry import register_classical


class Tiny64(Descriptor):
    """The first 8 bytes of BRIEF: a correct 64-bit plugin."""

    bits = 64
    dims = 64
    binary = True

    def __init__(self):
        self.brief = BriefDescriptor()

    def compute(self, image, keypoints_xy):
        kept, desc = self.brief.compute(image, keypoints_xy)
        return kept, np.ascontiguousarray(desc[:, :8])


class WrongWidth(Tiny64):
    def compute(self, image, keypoints_xy):
        kept, desc = self.brief.compute(image, keypoints_xy)
        return kept, desc  # 32 bytes, but it says 64 bits


class Noisy(Tiny64):
    calls = 0

    def compute(self, image, keypoints_xy):
        Noisy.calls += 1
        kept, desc = super().compute(image, keypoints_xy)
        return kept, desc ^ np.uint8(Noisy.calls % 2)


class EmptyBug(Tiny64):
    def compute(self, image, keypoints_xy):
        if len(keypoints_xy) == 0:
            raise IndexError("index 0 is out of bounds for axis 0 with size 0")
        return super().compute(image, keypoints_xy)


def _boom():
    raise RuntimeError("CUDA is not available")


def _registry(*entries: tuple[str, str, object]) -> DescriptorRegistry:
    reg = DescriptorRegistry()
    register_classical(reg)
    register_entry_points(reg, [PluginEntry(n, pkg, (lambda o=obj: o)) for n, pkg, obj in entries])
    return reg


def test_plugin_registered_with_origin_and_passes_the_contract(image):
    reg = _registry(("tiny64", "tinypkg 1.0", DescriptorPlugin(Tiny64, bits=64, binary=True,
                                                                 summary="8 bytes of BRIEF")))
    info = reg.info("tiny64")
    assert (info.bits, info.binary, info.origin, info.summary) == (64, True, "tinypkg 1.0",
                                                                   "8 bytes of BRIEF")
    assert reg.info("brief256").origin == "built-in" and reg.info("brief256").digest is None
    assert len(info.digest) == 16
    results = check_descriptor(reg, "tiny64", image)
    assert [r.check for r in results] == ["builds", "output shape and wire size", "deterministic",
                                          "empty input"]
    assert all(r.ok for r in results), results
    d = reg.make("tiny64")
    kept, desc = d.compute(image, np.array([[100.0, 100.0], [1.0, 1.0]], np.float32))
    assert kept.tolist() == [0] and desc.shape == (1, 8) and desc.dtype == np.uint8


def test_a_descriptor_subclass_is_a_plugin_too():
    reg = _registry(("tiny64", "tinypkg 1.0", Tiny64))
    assert (reg.info("tiny64").bits, reg.info("tiny64").summary) == (64, "The first 8 bytes of BRIEF: a correct 64-bit plugin.")


def test_digest_follows_package_version_plugin_version_and_weights(tmp_path):
    weights = tmp_path / "w.bin"
    weights.write_bytes(b"one")

    def digest(pkg, version="", w=None):
        plugin = DescriptorPlugin(Tiny64, bits=64, binary=True, version=version, weights=w)
        return _registry(("tiny64", pkg, plugin)).info("tiny64").digest

    base = digest("tinypkg 1.0", w=weights)
    assert base == digest("tinypkg 1.0", w=weights)
    assert base != digest("tinypkg 1.1", w=weights) != digest("tinypkg 1.0", "2", weights)
    weights.write_bytes(b"two")
    assert digest("tinypkg 1.0", w=weights) != base


@pytest.mark.parametrize(("plugin", "needle"), [
    (DescriptorPlugin(_boom, bits=64, binary=True), "its factory raised RuntimeError: CUDA is not available"),
    (DescriptorPlugin(Tiny64, bits=128, binary=True), "registered as bits=128 binary=True, its factory built bits=64"),
    (DescriptorPlugin(lambda: "x", bits=64, binary=True), "its factory returned str"),
])
def test_a_factory_that_raises_or_lies_is_one_line(plugin, needle):
    reg = _registry(("bad", "badpkg 0.3", plugin))
    with pytest.raises(DescriptorError) as err:
        reg.make("bad")
    msg = str(err.value)
    assert msg.startswith("descriptor plugin 'bad' (badpkg 0.3): ") and needle in msg
    assert "\n" not in msg
    assert not check_descriptor(reg, "bad")[0].ok


def test_wrong_output_shape_is_one_line_naming_plugin_and_package(image):
    reg = _registry(("wide", "widepkg 2.0", DescriptorPlugin(WrongWidth, bits=64, binary=True)))
    d = reg.make("wide")
    with pytest.raises(DescriptorError) as err:
        d.compute(image, np.array([[100.0, 100.0]], np.float32))
    assert str(err.value) == ("descriptor plugin 'wide' (widepkg 2.0): returned descriptors of "
                              "shape (1, 32) dtype uint8; its wire size bits=64 binary=True "
                              "means (1, 8) uint8")
    by_check = {r.check: r for r in check_descriptor(reg, "wide", image)}
    assert by_check["builds"].ok and not by_check["output shape and wire size"].ok


def test_the_contract_catches_nondeterminism_and_empty_input_bugs(image):
    reg = _registry(("noisy", "p 1", DescriptorPlugin(Noisy, bits=64, binary=True)),
                    ("emptybug", "p 1", DescriptorPlugin(EmptyBug, bits=64, binary=True)))
    noisy = {r.check: r.ok for r in check_descriptor(reg, "noisy", image)}
    assert noisy == {"builds": True, "output shape and wire size": True, "deterministic": False,
                     "empty input": True}
    empty = {r.check: r for r in check_descriptor(reg, "emptybug", image)}
    assert not empty["empty input"].ok and "compute raised IndexError" in empty["empty input"].detail
    assert empty["deterministic"].ok


def test_bad_input_is_still_the_standard_error(image):
    reg = _registry(("tiny64", "tinypkg 1.0", Tiny64))
    d = reg.make("tiny64")
    with pytest.raises(DescriptorError, match="keypoints_xy"):
        d.compute(image, np.zeros((3, 3), np.float32))
    with pytest.raises(DescriptorError, match="image"):
        d.compute(np.zeros((40, 40, 3), np.uint8), np.zeros((1, 2), np.float32))


def test_two_plugins_with_one_name_name_both_packages():
    reg = _registry(("same", "alpha 1.0", Tiny64), ("same", "beta 2.1", Tiny64),
                    ("fine", "alpha 1.0", Tiny64))
    with pytest.raises(DescriptorError) as err:
        reg.info("same")
    assert str(err.value) == ("plugin 'same' is declared twice, by alpha 1.0 and by beta 2.1; "
                              "uninstall one of them")
    assert "same" not in reg.names() and "fine" in reg.names()
    assert set(reg.problems()) == {"same"}


def test_a_plugin_named_like_a_built_in_is_refused():
    reg = _registry(("brief256", "copycat 0.1", Tiny64))
    with pytest.raises(DescriptorError, match="by the built-in descriptors and by copycat 0.1"):
        reg.make("brief256")


def test_a_plugin_that_cannot_be_loaded_breaks_only_its_name():
    def broken():
        raise ImportError("No module named 'cupy'")

    reg = DescriptorRegistry()
    register_classical(reg)
    register_entry_points(reg, [PluginEntry("gpu", "gpupkg 1.0", broken),
                                PluginEntry("odd", "oddpkg 1.0", lambda: 42)])
    with pytest.raises(DescriptorError, match=r"^descriptor plugin 'gpu' \(gpupkg 1.0\): loading "
                                              r"it raised ImportError: No module named 'cupy'$"):
        reg.make("gpu")
    with pytest.raises(DescriptorError, match="'odd' .*gives int; expected"):
        reg.info("odd")
    assert reg.make("orb256").bits == 256


def test_entry_points_of_an_installed_distribution_are_found(tmp_path, monkeypatch):
    from tests.mrsim.plugins_support import write_dist

    write_dist(tmp_path, "fake-descriptors", "1.2.3", {GROUP: {"fake64": "fake_desc:PLUGIN"}},
               {"fake_desc": """
                   from descriptors.plugins import DescriptorPlugin
                   from tests.descriptors.test_plugins import Tiny64
                   PLUGIN = DescriptorPlugin(Tiny64, bits=64, binary=True, summary="fake")
               """})
    monkeypatch.syspath_prepend(str(tmp_path))
    entries = [e for e in find_entry_points(GROUP) if e.name == "fake64"]
    assert [e.package for e in entries] == ["fake-descriptors 1.2.3"]
    reg = DescriptorRegistry()
    register_entry_points(reg, entries)
    assert reg.info("fake64").origin == "fake-descriptors 1.2.3"
    sys.modules.pop("fake_desc", None)


# -- TorchScript files ------------------------------------------------------------------------


def _save_net(path, in_px=32, dims=16, seed=0):
    import torch
    from torch import nn

    rng = np.random.default_rng(seed)
    net = nn.Sequential(nn.Flatten(), nn.Linear(in_px * in_px, dims))
    with torch.no_grad():
        net[1].weight.copy_(torch.from_numpy(rng.normal(0, 0.01, (dims, in_px * in_px))))
        net[1].bias.copy_(torch.from_numpy(rng.normal(0, 0.5, dims)))
    torch.jit.script(net).save(str(path))
    return net


def test_torchscript_float_and_binary(tmp_path, image):
    import torch

    net = _save_net(tmp_path / "net.pt")
    reg = DescriptorRegistry()
    name = f"torchscript:{tmp_path / 'net.pt'}"
    info = reg.info(name)
    assert (info.bits, info.binary, info.origin) == (16 * 32, False, "TorchScript file")
    kp = np.array([[100.0, 100.0], [160.0, 120.0], [2.0, 2.0]], np.float32)
    kept, real = reg.make(name).compute(image, kp)
    assert kept.tolist() == [0, 1] and real.shape == (2, 16) and real.dtype == np.float32
    from descriptors.patches import extract_patches

    patches = extract_patches(image, kp[:2], support_px=32, patch_px=32)
    with torch.no_grad():
        expected = net(torch.from_numpy(patches).unsqueeze(1).float()).numpy()
    np.testing.assert_allclose(real, expected, rtol=1e-5, atol=1e-4)
    b_info = reg.info(name + "?binary=true")
    assert (b_info.bits, b_info.binary, b_info.digest) == (16, True, info.digest)
    _, bits = reg.make(name + "?binary=true").compute(image, kp)
    np.testing.assert_array_equal(bits, np.packbits(expected > 0, axis=1))
    assert all(r.ok for r in check_descriptor(reg, name + "?binary=true", image))


def test_torchscript_digest_is_the_file_content(tmp_path):
    _save_net(tmp_path / "a.pt", seed=0)
    _save_net(tmp_path / "b.pt", seed=1)
    reg = DescriptorRegistry()
    assert reg.info(f"torchscript:{tmp_path / 'a.pt'}").digest != reg.info(
        f"torchscript:{tmp_path / 'b.pt'}").digest


def test_torchscript_bad_files_are_one_line(tmp_path):
    import torch

    reg = DescriptorRegistry()
    (tmp_path / "junk.pt").write_bytes(b"not a zip archive at all")
    torch.save({"weight": torch.zeros(3)}, tmp_path / "state.pt")
    _save_net(tmp_path / "big.pt", in_px=64)
    _save_net(tmp_path / "odd.pt", dims=12)
    cases = {
        "missing.pt": "TorchScript file {d}/missing.pt does not exist",
        "junk.pt": "{d}/junk.pt is not a TorchScript file",
        "state.pt": "{d}/state.pt is not a TorchScript file",
        "big.pt": "{d}/big.pt does not take (N, 1, 32, 32) grey patches",
        "odd.pt?binary=true": "binary codes need D a multiple of 8, {d}/odd.pt gives D=12",
        "odd.pt?bin=1": "unknown option 'bin=1'; allowed: binary=true, binary=false",
    }
    for file, needle in cases.items():
        with pytest.raises(DescriptorError) as err:
            reg.info(f"torchscript:{tmp_path / file}")
        msg = str(err.value)
        assert "\n" not in msg and needle.format(d=tmp_path) in msg, msg


@pytest.mark.parametrize("name", ["brief256", "orb256", "sift128", "student64", "teacher128"])
def test_built_ins_pass_the_contract_function(name, image):
    """``mrsim descriptors check`` holds plugins to what the built-ins meet (binary and float,
    classical and CNN; test_contract.py checks every built-in more closely)."""
    from descriptors.registry import CNN_MODELS
    from descriptors.weights import WEIGHTS_DIR

    if name in CNN_MODELS and not (WEIGHTS_DIR / f"{name}.pt").is_file():
        pytest.skip(f"no shipped weights for {name}")
    from descriptors import default_registry

    results = check_descriptor(default_registry(), name, image)
    assert all(r.ok for r in results), results
