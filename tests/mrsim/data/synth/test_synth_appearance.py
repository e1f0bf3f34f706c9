"""The appearances of the synthetic hall: easy kept bit-identical, euroc/hard cameras that obey
the exact geometry through the lens, auto-exposure in range, blur from motion, lighting states."""

from __future__ import annotations

import hashlib

import cv2
import numpy as np
import pytest

from mrsim.data.synth import APPEARANCE_NAMES, get_appearance, make_sequence
from mrsim.data.synth.appearance import EUROC_CAM0_DISTORTION
from mrsim.data.synth.lighting import lighting_state
from mrsim.errors import ConfigError


@pytest.fixture(scope="module")
def euroc():
    return make_sequence("MH_01", seed=0, duration_s=30.0, appearance="euroc")


def test_names_and_errors():
    assert set(APPEARANCE_NAMES) == {"easy", "euroc", "hard"}
    with pytest.raises(ConfigError, match=r"unknown appearance 'eurok' \(did you mean 'euroc'\?\)"):
        get_appearance("eurok")
    with pytest.raises(ConfigError, match="allowed: easy, euroc, hard"):
        make_sequence("MH_01", appearance="sunny")


# world v1 frames made by the code before appearances existed (commit ba00680), with these
# library versions; other versions may draw the textures differently
_EASY_DIGEST = "f169e6200e6ce9aed3a3489db6504046"
_EASY_VERSIONS = ("5.1.0", "2.4.6", "0.26.0")


def test_easy_is_world_v1_bit_for_bit():
    import skimage

    if (cv2.__version__, np.__version__, skimage.__version__) != _EASY_VERSIONS:
        pytest.skip("the pinned digest was made with OpenCV/NumPy/scikit-image "
                    f"{'/'.join(_EASY_VERSIONS)}")
    s = make_sequence("MH_02", seed=0, appearance="easy")
    assert s.origin == "synthetic:MH_02 (world v1, seed 0)"
    h = hashlib.sha256()
    for i in (0, 333, 1500):
        for cam in (0, 1):
            h.update(s.image(i, cam).tobytes())
        h.update(s.depth(i).tobytes())
    assert h.hexdigest()[:32] == _EASY_DIGEST


def test_euroc_declares_the_real_lens_and_names_its_world(euroc):
    assert euroc.origin == "synthetic:MH_01 (world v2-euroc, seed 0)"
    assert euroc.cam0.distortion == EUROC_CAM0_DISTORTION and euroc.cam0.is_distorted
    assert euroc.cam1.is_distorted
    assert make_sequence("MH_01", duration_s=1.0, appearance="hard").origin.endswith(
        "(world v2-hard, seed 0)")


def test_raw_frames_obey_the_exact_depth_through_the_lens(euroc):
    """Corners of two raw frames 0.1 s apart, undistorted, back-projected with the exact depth of
    the first frame and moved by the true relative pose, land on their match in the second:
    within a pixel (blur, noise and the lens resampling cost ~0.3 px against the easy world's
    ~0.5) and without a systematic offset."""
    i, j = 300, 302
    K, D = euroc.cam0.K, np.asarray(euroc.cam0.distortion)
    a, b = euroc.image(i), euroc.image(j)
    orb = cv2.ORB_create(1500)
    ka, da = orb.detectAndCompute(a, None)
    kb, db = orb.detectAndCompute(b, None)
    m = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(da, db)
    m = [x for x in m if ka[x.queryIdx].octave == 0 and kb[x.trainIdx].octave == 0]
    pa = np.array([ka[x.queryIdx].pt for x in m], np.float64)
    pb = np.array([kb[x.trainIdx].pt for x in m], np.float64)
    ua = cv2.undistortPoints(pa.reshape(-1, 1, 2), K, D, P=K).reshape(-1, 2)
    ub = cv2.undistortPoints(pb.reshape(-1, 1, 2), K, D, P=K).reshape(-1, 2)
    depth = euroc.depth(i)
    inside = (ua[:, 0] >= 0) & (ua[:, 0] < 751) & (ua[:, 1] >= 0) & (ua[:, 1] < 479)
    ua, ub = ua[inside], ub[inside]
    z = depth[np.rint(ua[:, 1]).astype(int), np.rint(ua[:, 0]).astype(int)]
    ok = np.isfinite(z)
    X = np.linalg.inv(K) @ np.vstack([ua[ok].T, np.ones(ok.sum())]) * z[ok]
    T = np.linalg.inv(euroc.T_world_cam(j)) @ euroc.T_world_cam(i)
    Xb = T[:3, :3] @ X + T[:3, 3:4]
    proj = (K @ Xb)[:2] / Xb[2]
    err = proj.T - ub[ok]
    assert ok.sum() > 80
    assert np.median(np.linalg.norm(err, axis=1)) < 1.0
    assert np.all(np.abs(np.median(err, axis=0)) < 0.3)


def test_depth_is_the_undistorted_pinhole_depth(euroc):
    d = euroc.depth(200)
    assert d.shape == (480, 752) and d.dtype == np.float32
    assert np.isfinite(d).mean() > 0.99 and np.nanmin(d) > 0.05


def test_auto_exposure_stays_in_range_and_hits_the_target(euroc):
    look = euroc.appearance
    means, exposures = [], []
    for i in range(40, 600, 40):
        e = euroc.exposure(i)
        assert look.exposure_min_s <= e.exposure_s <= look.exposure_max_s
        assert 1.0 <= e.gain <= look.gain_max
        exposures.append(e.exposure_s)
        means.append(euroc.image(i).mean())
    assert abs(np.mean(means) - look.target_grey_dn) < 25
    assert np.ptp(exposures) > 0  # it adapts


def test_dark_sequences_need_more_exposure_or_gain():
    bright = make_sequence("MH_02", duration_s=2.0, appearance="euroc")
    dark = make_sequence("MH_04", duration_s=2.0, appearance="euroc")
    product = [(e.exposure_s * e.gain) for e in (bright.exposure(10), dark.exposure(10))]
    assert product[1] > 1.5 * product[0]


def test_lighting_states_differ_between_sequences_and_repeat():
    look = get_appearance("euroc")
    a, b = lighting_state("MH_01", look), lighting_state("MH_02", look)
    assert not np.array_equal(a.intensity, b.intensity)
    np.testing.assert_array_equal(a.intensity, lighting_state("MH_01", look).intensity)
    lit = a.irradiance(np.array([[a.lamps_xyz[0, 0], a.lamps_xyz[0, 1], -1.6]]),
                       np.array([[0.0, 0.0, 1.0]]))
    facing_away = a.irradiance(np.array([[0.0, 0.0, -1.6]]), np.array([[0.0, 0.0, -1.0]]))
    assert lit[0] > a.ambient and facing_away[0] == pytest.approx(a.ambient)


def test_motion_blur_follows_the_true_motion():
    """The same pose, still and moving: the moving frame is blurred (less high-frequency
    energy); a still camera gets the same sharpness as a pose rendered without motion."""
    s = make_sequence("MH_03", duration_s=40.0, appearance="hard")
    speed = np.linalg.norm(s.ground_truth.velocities_m_s[::10], axis=1)
    fast = int(np.argmax(speed))
    moving = s.image(fast)
    still, _ = s.render(s.T_world_cam(fast))
    lap = [cv2.Laplacian(x, cv2.CV_64F).var() for x in (moving, still)]
    assert lap[0] < 0.9 * lap[1]


def test_frames_are_deterministic_and_cached_per_appearance(tmp_path, monkeypatch):
    monkeypatch.setenv("MRSIM_CACHE", str(tmp_path))
    a = make_sequence("MH_05", seed=1, duration_s=2, appearance="euroc").image(30)
    b = make_sequence("MH_05", seed=1, duration_s=2, appearance="euroc").image(30)
    c = make_sequence("MH_05", seed=1, duration_s=2, appearance="hard").image(30)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_world_photographs_never_train_vocabularies():
    from mrsim.data.synth.materials import WORLD_IMAGE_FILES
    from mrsim.server.vocab_build import SKIMAGE_IMAGES

    stems = {f.rsplit(".", 1)[0] for f in WORLD_IMAGE_FILES}
    aliases = {"cat": "chelsea", "clock": "clock_motion", "immunohistochemistry": "ihc"}
    training = {aliases.get(n, n) for n in SKIMAGE_IMAGES}
    assert stems and not stems & training


def test_a_training_hall_without_photographs():
    """``hall-procedural`` (for descriptor training data) is another hall: no photograph, and
    built from any layout seed."""
    from mrsim.data.synth.world import WORLD_SEED, build_world

    train = build_world(WORLD_SEED + 7, recipe="hall-procedural")
    assert train.key["textures"].startswith("hall-procedural") and train.version == "v2"
    with pytest.raises(ValueError, match="unknown texture recipe"):
        build_world(WORLD_SEED, recipe="chrome")


def test_cache_keys_carry_what_decides_the_pixels(monkeypatch):
    """Frames and features of the calibrated worlds are keyed on the hall camera's version too,
    so a changed camera model never reuses old cached frames; the easy world keeps its keys."""
    import mrsim.data.synth.hall_camera as hall_camera
    from mrsim.robot.features import sequence_identity

    euroc = make_sequence("MH_01", duration_s=1.0, appearance="euroc")
    easy = make_sequence("MH_01", duration_s=1.0, appearance="easy")
    assert easy.data_version == "" and "hall camera" in euroc.data_version
    before = (euroc._frame_key(3, 0), sequence_identity(euroc))
    monkeypatch.setattr(hall_camera, "HALL_CAMERA_VERSION", hall_camera.HALL_CAMERA_VERSION + 1)
    assert euroc._frame_key(3, 0) != before[0] and sequence_identity(euroc) != before[1]
