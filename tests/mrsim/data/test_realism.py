"""Realism statistics (``mrsim.data.realism``) and ``mrsim data realism``: known answers on
constructed images, frame selection, the report files, one-line errors, and the real figures of
the shared EuRoC V1_01 frames (skipped without them)."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from mrsim.cli import main
from mrsim.data.realism import stats
from mrsim.data.realism.measure import REAL, STATISTIC_KEYS, SYNTHETIC, measure_sequence
from mrsim.data.realism.report import build_report, report_csv, table_text, write_report
from mrsim.data.realism.selection import (
    FROM_GROUND_TRUTH, FROM_IMAGES, MOVING_GAPS, STATIC_GAP, select_frames, spread_indices,
)
from mrsim.data.types import PinholeCamera, Sequence, Trajectory

H, W = 240, 320
T0_NS = 1_403_636_580_000_000_000


def texture(seed: int = 0, shape=(300, 900)) -> np.ndarray:
    """Blurred random noise stretched to 0..255: corners everywhere."""
    import cv2

    rng = np.random.default_rng(seed)
    tex = cv2.GaussianBlur(rng.uniform(0, 255, shape).astype(np.float32), (0, 0), 2.0)
    return cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


class PanSequence(Sequence):
    """A camera that rests for ``still_frames`` frames, then pans ``shift_px`` a frame across
    one texture; each frame carries its own Gaussian noise of ``noise_dn``. The ground truth
    (when ``with_ground_truth``) says the same: still, then 0.5 m/s."""

    source = "synthetic"

    def __init__(self, n_frames: int = 40, still_frames: int = 16, shift_px: int = 3,
                 noise_dn: float = 1.5, seed: int = 0, name: str = "PAN_01",
                 with_ground_truth: bool = True):
        self.name, self.origin = name, f"test:pan (seed {seed})"
        self.cam0 = PinholeCamera(W, H, 300.0, 300.0, W / 2, H / 2)
        self.cam1 = None
        self.imu = None
        self.frame_t_ns = T0_NS + np.arange(n_frames, dtype=np.int64) * 50_000_000
        self.offset_px = np.maximum(np.arange(n_frames) - (still_frames - 1), 0) * shift_px
        self._texture = texture(seed, (H + 40, W + 40 + int(self.offset_px[-1])))
        self._noise = [np.random.default_rng(np.random.SeedSequence([seed, k]))
                       .normal(0.0, noise_dn, (H, W)) for k in range(n_frames)]
        self.has_ground_truth = with_ground_truth
        t_ns = T0_NS + np.arange(n_frames * 10 - 9, dtype=np.int64) * 5_000_000
        moving_s = np.maximum((t_ns - self.frame_t_ns[still_frames - 1]) * 1e-9, 0.0)
        xyz = np.stack([0.5 * moving_s, 0 * moving_s, 0 * moving_s], axis=1)
        self.ground_truth = Trajectory(t_ns, xyz, np.tile([0.0, 0.0, 0.0, 1.0], (len(t_ns), 1)))

    def image(self, index: int, cam: int = 0) -> np.ndarray:
        x = 20 + int(self.offset_px[index])
        frame = self._texture[20:20 + H, x:x + W] + self._noise[index]
        return np.clip(np.round(frame), 0, 255).astype(np.uint8)


# -- statistics on images whose answer is known --------------------------------------------------


def test_a_flat_image_is_flat_and_has_no_corners():
    flat = np.full((H, W), 77, np.uint8)
    assert stats.flat_fraction(flat) == 1.0
    assert stats.laplacian_variance(flat) == pytest.approx(0.0, abs=1e-12)
    assert stats.shi_tomasi_corners(flat) == 0
    assert stats.corner_spread(flat) == 0.0
    summary = stats.intensity_summary(flat)
    assert (summary.mean_dn, summary.p5_dn, summary.p50_dn, summary.p95_dn) == (77, 77, 77, 77)
    assert summary.saturated_fraction == summary.dark_fraction == 0.0


def test_a_checkerboard_has_its_inner_corners_and_edges():
    yy, xx = np.indices((160, 200))
    board = (((yy // 20) + (xx // 20)) % 2 * 255).astype(np.uint8)
    assert stats.shi_tomasi_corners(board) == 9 * 7  # the inner corners of 10 x 8 squares
    assert 0.5 < stats.flat_fraction(board) < 1.0  # flat squares, sharp edges
    assert stats.laplacian_variance(board) > 1000


def test_intensity_summary_counts_the_clipped_tails():
    img = np.zeros((10, 10), np.uint8)
    img[:, 5:] = 255
    s = stats.intensity_summary(img)
    assert s.mean_dn == pytest.approx(127.5)
    assert s.saturated_fraction == 0.5 and s.dark_fraction == 0.5
    assert (s.p5_dn, s.p95_dn) == (0, 255)


def test_corner_spread_counts_grid_cells():
    img = np.zeros((H, W), np.uint8)
    assert stats.corner_spread(img, corners_xy=np.array([[1.0, 1.0], [2.0, 2.0]])) == 1 / 48
    everywhere = np.array([[(c + 0.5) * W / 8, (r + 0.5) * H / 6]
                           for c in range(8) for r in range(6)])
    assert stats.corner_spread(img, corners_xy=everywhere) == 1.0
    left_half = texture()[:H, :W].copy()
    left_half[:, W // 2:] = 128
    assert 0.3 < stats.corner_spread(left_half) <= 0.5


def test_temporal_noise_of_identical_frames_is_zero_and_of_known_noise_is_that_noise():
    a = texture()[:H, :W]
    assert stats.temporal_noise_dn(a, a) == 0.0
    rng = np.random.default_rng(1)
    base = np.full((H, W), 128.0)
    noisy = [np.clip(np.round(base + rng.normal(0, 2.0, base.shape)), 0, 255).astype(np.uint8)
             for _ in range(2)]
    assert stats.temporal_noise_dn(*noisy) == pytest.approx(2.0, rel=0.05)
    # a bright spot that moved is left out by the clipping
    moved = noisy[1].copy()
    moved[100:104, 100:104] = 255
    assert stats.temporal_noise_dn(noisy[0], moved) == pytest.approx(2.0, rel=0.05)


def test_a_shifted_copy_matches_almost_every_corner():
    tex = texture()
    a, b = tex[20:260, 20:340], tex[20:260, 23:343]
    fa, fb = stats.describe(a), stats.describe(b)
    assert len(fa.xy) > 200
    assert stats.f_ransac_inliers(fa, fa) == len(fa.xy)
    assert stats.f_ransac_inliers(fa, fb) >= 0.9 * min(len(fa.xy), len(fb.xy))
    other = stats.describe(texture(seed=5)[:H, :W])
    assert stats.f_ransac_inliers(fa, other) < 0.1 * len(fa.xy)  # unrelated images
    assert stats.median_flow_px(a, b) == pytest.approx(3.0, abs=0.05)
    assert stats.median_flow_px(a, a) == pytest.approx(0.0, abs=1e-3)


def test_klt_survival_is_full_when_still_and_lost_on_another_image():
    a = texture()[:H, :W]
    assert np.array_equal(stats.klt_survival([a, a, a]), [1.0, 1.0])
    noise = np.random.default_rng(3).integers(0, 256, a.shape, dtype=np.uint8)
    assert stats.klt_survival([a, noise])[0] < 0.05
    survival = stats.klt_survival([texture()[20:260, 20 + 2 * k:340 + 2 * k] for k in range(6)])
    assert np.all(np.diff(survival) <= 0) and survival[-1] > 0.9


def test_statistics_reject_non_grey_images():
    with pytest.raises(ValueError, match="uint8 grey image"):
        stats.laplacian_variance(np.zeros((4, 4, 3), np.uint8))


# -- frame selection --------------------------------------------------------------------------


def test_spread_indices():
    assert spread_indices(100, 5) == (0, 25, 50, 74, 99)
    assert spread_indices(3, 40) == (0, 1, 2)
    assert spread_indices(0, 4) == ()


@pytest.mark.parametrize("with_gt", [True, False])
def test_static_and_moving_windows_come_from_ground_truth_or_images(with_gt):
    seq = PanSequence(n_frames=40, still_frames=16, with_ground_truth=with_gt)
    sel = select_frames(seq, frames=6, static_windows=3, moving_windows=2)
    assert sel.motion_from == (FROM_GROUND_TRUTH if with_gt else FROM_IMAGES)
    assert len(sel.spread) == 6
    assert sel.static and all(s + STATIC_GAP <= 15 for s in sel.static)  # inside the rest
    assert len(sel.moving) == 2 and all(s >= 15 for s in sel.moving)
    assert sel.moving[0] + max(MOVING_GAPS) <= sel.moving[1]  # no shared step while possible


def test_measure_sequence_gives_every_statistic():
    seq = PanSequence(n_frames=40, still_frames=16, noise_dn=1.5)
    m = measure_sequence(seq, SYNTHETIC, frames=5, static_windows=2, moving_windows=2)
    assert set(m.samples) == set(STATISTIC_KEYS)
    assert len(m.samples["laplacian_var"]) == 5 and len(m.samples["static_brief_inliers"]) == 2
    assert m.median("temporal_noise_dn") == pytest.approx(1.5, rel=0.1)
    assert m.median("klt_survival_gap1") > 0.9
    assert m.median("moving_brief_inliers_gap1") > m.median("moving_brief_inliers_gap10") > 0
    assert m.histogram.sum() == 5 * H * W and 0 < len(m.sample_frames) <= 4


# -- the report and its files --------------------------------------------------------------------


def test_report_table_files_and_figure(tmp_path):
    synthetic = PanSequence(noise_dn=2.0)
    real = PanSequence(noise_dn=1.0, seed=1, name="REAL_01", shift_px=1)
    from mrsim.data.realism.report import RealismReport

    report = RealismReport(
        sources=(measure_sequence(synthetic, SYNTHETIC, frames=4, static_windows=2,
                                  moving_windows=1),
                 measure_sequence(real, REAL, frames=4, static_windows=2, moving_windows=1)),
        appearance=None)
    rows = {r.key: r for r in report.rows()}
    noise = rows["temporal_noise_dn"]
    assert noise.ratio == pytest.approx(noise.synthetic / noise.real) and noise.ratio > 1.5
    text = table_text(report)
    assert "statistic" in text.splitlines()[2] and "ratio" in text.splitlines()[2]
    line = next(ln for ln in text.splitlines() if ln.startswith("temporal noise (DN), static, adj"))
    assert line.split()[-1] == f"{noise.ratio:.2f}x"
    paths = write_report(report, tmp_path / "out")
    assert [p.name for p in paths] == ["realism.json", "realism.csv", "realism.png"]
    data = json.loads(paths[0].read_text())
    assert [s["name"] for s in data["sources"]] == ["PAN_01", "REAL_01"]
    assert {s["key"] for s in data["statistics"]} == set(STATISTIC_KEYS)
    assert paths[1].read_text() == report_csv(report)
    assert paths[2].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_without_real_frames_only_the_synthetic_column_is_filled():
    from mrsim.data.realism.report import RealismReport

    report = RealismReport(sources=(measure_sequence(PanSequence(), SYNTHETIC, frames=3,
                                                     static_windows=1, moving_windows=1),),
                           appearance=None)
    assert all(math.isnan(r.real) and math.isnan(r.ratio) for r in report.rows())
    assert "synthetic column only" in table_text(report)


# -- the command line ----------------------------------------------------------------------------


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def fake_synth(monkeypatch):
    """mrsim.data.synth stood in for by PanSequences (fast, no renderer)."""
    import sys
    import types

    import mrsim.data

    fake = types.ModuleType("mrsim.data.synth")
    fake.KNOWN_SEQUENCES = ("MH_01", "MH_02", "MH_03")
    fake.APPEARANCES = ("easy", "euroc", "hard")
    fake.DEFAULT_APPEARANCE = "euroc"
    fake.get_appearance = lambda name, where="world.appearance": name  # checked by the caller
    fake.calls = []

    def make_sequence(name, seed=0, duration_s=None, appearance="euroc", **_):
        fake.calls.append((name, appearance))
        return PanSequence(n_frames=32, name=name, seed=seed)

    fake.make_sequence = make_sequence
    monkeypatch.setitem(sys.modules, "mrsim.data.synth", fake)
    monkeypatch.setattr(mrsim.data, "synth", fake, raising=False)
    return fake


def _real_folder(tmp_path, *, images=True, ground_truth=True):
    from mrsim.data.asl_writer import write_asl

    seq = PanSequence(n_frames=32, seed=2, name="REAL_01", noise_dn=1.0)
    folder = write_asl(seq, tmp_path / "REAL_01", images=images, depth=False)
    if not ground_truth:
        shutil.rmtree(folder / "mav0" / "state_groundtruth_estimate0")
    return folder


def test_cli_prints_the_table_and_writes_the_files(tmp_path, capsys, fake_synth):
    real = _real_folder(tmp_path, ground_truth=False)
    rc, out, err = _run(capsys, "data", "realism", "--sequence", "MH_01", "MH_02", "--real",
                        str(real), "--frames", "4", "--static-pairs", "2", "--moving-windows", "1",
                        "--out", str(tmp_path / "out"))
    assert rc == 0, err
    header = next(ln for ln in out.splitlines() if ln.startswith("statistic"))
    assert header.split() == [
        "statistic", "synthetic", "real", "ratio", "MH_01", "MH_02", "REAL_01"]
    assert "real REAL_01: 4 frames" in out and "from image motion" in out
    assert (tmp_path / "out" / "realism.png").is_file() and "wrote" in out
    assert fake_synth.calls == [("MH_01", "euroc"), ("MH_02", "euroc")]  # the world's default


def test_cli_builds_the_synthetic_world_with_the_appearance_asked_for(capsys, fake_synth):
    rc, out, err = _run(capsys, "data", "realism", "--sequence", "MH_03", "--no-real",
                        "--appearance", "hard", "--frames", "3", "--static-pairs", "1",
                        "--moving-windows", "1")
    assert rc == 0, err
    assert fake_synth.calls == [("MH_03", "hard")]
    assert out.startswith("synthetic appearance: hard")


@pytest.mark.parametrize("argv, message", [
    (["--sequence", "MH_1"], "unknown synthetic sequence 'MH_1' (did you mean"),
    (["--appearance", "eurco"], "--appearance: unknown appearance 'eurco' (did you mean "
                                "'euroc'?); allowed: easy, euroc, hard"),
    (["--frames", "0"], "--frames must be a positive whole number, got 0"),
    (["--duration", "-1"], "--duration must be > 0 seconds"),
    (["--static-pairs", "-2"], "--static-pairs must be >= 0, got -2"),
    (["--ground-truth", "a.txt", "b.txt"], "2 ground-truth files for 1 real folders"),
])
def test_cli_user_errors_are_one_line(tmp_path, capsys, fake_synth, argv, message):
    real = _real_folder(tmp_path)
    rc, out, err = _run(capsys, "data", "realism", "--real", str(real), *argv)
    assert rc == 1 and out == ""
    assert err.count("\n") == 1 and message in err


def test_cli_a_folder_without_cam0_frames_says_so(tmp_path, capsys, fake_synth):
    rc, out, err = _run(capsys, "data", "realism", "--real", str(_real_folder(tmp_path,
                                                                               images=False)))
    assert rc == 1 and out == "" and err.count("\n") == 1
    assert "no cam0 frames" in err
    rc, _, err = _run(capsys, "data", "realism", "--real", str(tmp_path))
    assert rc == 1 and err.count("\n") == 1 and "not an EuRoC ASL folder" in err


# -- real EuRoC frames ---------------------------------------------------------------------------


def test_real_v101_figures_are_in_range(shared_data):
    """The shared V1_01 frames: the issue's real column (368 / 294 / 0.238 / 196, noise 1.44)
    within sampling error, the camera found still from its images, no moving window."""
    from mrsim.data.realism.report import open_real

    m = measure_sequence(open_real(shared_data / "euroc_v101_micro"), REAL, frames=10,
                         static_windows=6, moving_windows=2)
    assert m.selection.motion_from == FROM_IMAGES and m.selection.moving == ()
    assert 330 < m.median("laplacian_var") < 400
    assert 260 < m.median("shi_tomasi_corners") < 330
    assert 0.22 < m.median("flat_fraction") < 0.26
    assert 160 < m.median("static_brief_inliers") < 250
    assert 1.0 < m.median("temporal_noise_dn") < 1.6
    assert 1.2 < m.median(f"temporal_noise_dn_gap{STATIC_GAP}") < 1.7
    assert 0.05 < m.median("saturated_fraction") < 0.2  # the bright window of the Vicon room


def test_real_v101_with_ground_truth_is_still(shared_data):
    from mrsim.data.realism.report import open_real

    seq = open_real(shared_data / "euroc_v101_micro",
                    shared_data / "euroc_gt" / "V1_01_easy_original.txt")
    sel = select_frames(seq, frames=4, static_windows=4, moving_windows=2)
    assert sel.motion_from == FROM_GROUND_TRUTH
    assert sel.examined_steps == 73 and sel.still_steps == 73 and sel.moving == ()
    assert all(s >= 21 for s in sel.static)  # ground truth starts 1.04 s after the first frame


@pytest.mark.slow
def test_synthetic_flights_rest_on_the_table_and_the_report_runs(shared_data, tmp_path):
    """The renderer's MH_01: still windows only where the flight rests (the first 2 s and
    6.5-8 s, before take-off), moving windows in flight; the full report against V1_01."""
    report = build_report(["MH_01"], [shared_data / "euroc_v101_micro"], frames=6,
                          duration_s=20.0, static_windows=6, moving_windows=3)
    synthetic = report.of_kind(SYNTHETIC)[0]
    t_s = lambda i: i / 20.0  # noqa: E731
    # the flight is exactly still over 0-2.06 s and 6.42-7.63 s; below 0.03 m/s and 0.05 rad/s
    # over 0-2.15 s and 6.30-7.75 s
    assert all(t_s(s + STATIC_GAP) <= 2.15 or 6.3 <= t_s(s) <= t_s(s + STATIC_GAP) <= 7.75
               for s in synthetic.selection.static)
    assert len(synthetic.selection.moving) == 3
    rows = {r.key: r for r in report.rows()}
    assert all(math.isfinite(rows[k].synthetic) for k in STATISTIC_KEYS)
    write_report(report, tmp_path)
