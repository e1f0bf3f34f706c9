"""One contract test over every registered descriptor (Gymnasium's env-checker idea)."""

import numpy as np
import pytest

from descriptors import DescriptorError, default_registry, detect_corners
from descriptors.registry import CNN_MODELS
from descriptors.weights import WEIGHTS_DIR


NAMES = default_registry().names()


def test_every_cnn_descriptor_ships_its_weights():
    """A missing weight file is a broken checkout: it fails here (and in the contract below)."""
    missing = [n for n in CNN_MODELS if not (WEIGHTS_DIR / f"{n}.pt").is_file()]
    assert not missing, f"no shipped weights in {WEIGHTS_DIR} for {missing}"


@pytest.fixture(scope="module", params=NAMES)
def descriptor(request):
    return default_registry().make(request.param)


@pytest.fixture(scope="module")
def keypoints(image):
    return detect_corners(image, 60)


def test_shape_dtype_and_detected_corners_all_kept(descriptor, image, keypoints):
    kept, desc = descriptor.compute(image, keypoints)
    np.testing.assert_array_equal(kept, np.arange(len(keypoints)))
    assert kept.dtype == np.int64
    if descriptor.binary:
        assert desc.dtype == np.uint8 and desc.shape == (len(keypoints), descriptor.bits // 8)
        assert descriptor.dims == descriptor.bits
    else:
        assert desc.dtype == np.float32 and desc.shape == (len(keypoints), descriptor.dims)
        assert descriptor.bits == 32 * descriptor.dims
        assert np.all(np.isfinite(desc))
    info = default_registry().info(descriptor.name)
    assert (info.bits, info.binary) == (descriptor.bits, descriptor.binary)


def test_deterministic(descriptor, image, keypoints):
    k1, d1 = descriptor.compute(image, keypoints)
    k2, d2 = default_registry().make(descriptor.name).compute(image.copy(), keypoints.copy())
    np.testing.assert_array_equal(k1, k2)
    np.testing.assert_array_equal(d1, d2)


def test_informative(descriptor, image, keypoints):
    # distinct corners give distinct descriptors
    _, desc = descriptor.compute(image, keypoints)
    assert len(np.unique(desc, axis=0)) > 0.9 * len(desc)


def test_empty_input(descriptor, image):
    for empty in (np.empty((0, 2), np.float32), []):
        kept, desc = descriptor.compute(image, empty)
        assert kept.shape == (0,)
        width = descriptor.bits // 8 if descriptor.binary else descriptor.dims
        assert desc.shape == (0, width)


def test_border_keypoints_dropped_not_crashing(descriptor, image):
    h, w = image.shape
    kp = np.array([[0, 0], [w - 1, h - 1], [w / 2, h / 2], [-5, 10], [w + 3, h / 2], [2, h / 2]],
                  np.float32)
    kept, desc = descriptor.compute(image, kp)
    assert 2 in kept.tolist()
    assert not {0, 1, 3, 4, 5} & set(kept.tolist())
    assert len(desc) == len(kept)


def test_order_follows_keypoints(descriptor, image, keypoints):
    _, d = descriptor.compute(image, keypoints)
    rev = keypoints[::-1].copy()
    _, d_rev = descriptor.compute(image, rev)
    np.testing.assert_array_equal(d_rev, d[::-1])


def test_bad_shapes(descriptor, image, keypoints):
    with pytest.raises(DescriptorError, match="keypoints_xy"):
        descriptor.compute(image, np.zeros((3, 3), np.float32))
    with pytest.raises(DescriptorError, match="image"):
        descriptor.compute(np.zeros((40, 40, 3), np.uint8), keypoints)
