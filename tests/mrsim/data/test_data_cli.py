"""``mrsim data synth`` and ``mrsim data info``: output, files written, one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from mrsim.cli import main
from mrsim.data.euroc import EurocSequence
from tests.mrsim.data.test_asl_roundtrip import install_fake_synth, write_tiny


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def _field(out: str, name: str) -> str:
    return next(line for line in out.splitlines() if line.startswith(name))


def test_info_on_a_folder(tmp_path, capsys):
    _, folder = write_tiny(tmp_path / "MH_01_easy")
    rc, out, err = _run(capsys, "data", "info", str(folder))
    assert rc == 0 and err == ""
    assert _field(out, "sequence").split()[1] == "MH_01"
    assert "0.150 s" in _field(out, "duration")
    assert _field(out, "frames").split()[1:] == ["cam0", "4,", "stereo", "pairs", "4"]
    assert "fu 30.5 fv 30.25 cu 19.5 cv 14.5" in _field(out, "cam0")
    assert "samples at 200 Hz" in _field(out, "imu") and "40 samples" in _field(out, "imu")
    assert _field(out, "depth").split()[1] == "yes"
    gt = _field(out, "ground truth")
    assert "33 poses" in gt and "starts +0.035 s after the first frame" in gt and "3/4 frames" in gt


def test_info_on_real_micro(shared_data, capsys):
    gt = shared_data / "euroc_gt" / "V1_01_easy_original.txt"
    rc, out, _ = _run(capsys, "data", "info", str(shared_data / "euroc_v101_micro"),
                      "--ground-truth", str(gt))
    assert rc == 0
    assert _field(out, "dropped rows").startswith("dropped rows  cam0 0, cam1 4")
    assert "baseline 0.110" in _field(out, "stereo")
    assert "29120 samples" in _field(out, "imu")
    assert "path length 58.59 m, starts +1.040 s after the first frame; 74/95" in _field(
        out, "ground truth")


def test_info_errors_are_one_line(tmp_path, capsys):
    rc, out, err = _run(capsys, "data", "info", str(tmp_path / "absent"))
    assert rc == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith("mrsim: error: dataset folder")
    rc, _, err = _run(capsys, "data", "info", str(tmp_path))
    assert rc == 1 and "not an EuRoC ASL folder: missing mav0/" in err


def test_synth_writes_a_folder_the_loader_reads(tmp_path, capsys, monkeypatch):
    install_fake_synth(monkeypatch)
    out_dir = tmp_path / "MH_02"
    rc, out, err = _run(capsys, "data", "synth", "--sequence", "MH_02", "--out", str(out_dir),
                        "--duration", "0.2", "--seed", "5")
    assert rc == 0, err
    assert out.startswith(f"wrote {out_dir}: MH_02 (seed 5)")
    seq = EurocSequence(out_dir)
    assert seq.name == "MH_02" and len(seq.frame_t_ns) == 5 and seq.has_depth
    assert seq.image(4, 1).shape == (30, 40)
    rc, out, _ = _run(capsys, "data", "info", "synthetic:MH_02", "--seed", "5")
    assert rc == 0 and "synthetic: synthetic:MH_02 (seed 5)" in _field(out, "sequence")


def test_synth_no_images_no_depth(tmp_path, capsys, monkeypatch):
    install_fake_synth(monkeypatch)
    out_dir = tmp_path / "x"
    rc, _, _ = _run(capsys, "data", "synth", "--sequence", "MH_01", "--out", str(out_dir),
                    "--no-images", "--no-depth")
    assert rc == 0
    seq = EurocSequence(out_dir)
    assert not seq.images_present and not seq.has_depth and len(seq.frame_t_ns) == 4
    assert not list(out_dir.rglob("*.png"))
    rc, out, _ = _run(capsys, "data", "info", str(out_dir))
    assert rc == 0 and "no PNGs were written" in _field(out, "frames")
    # writing again needs --overwrite
    rc, _, err = _run(capsys, "data", "synth", "--sequence", "MH_01", "--out", str(out_dir))
    assert rc == 1 and "already exists" in err
    rc, _, _ = _run(capsys, "data", "synth", "--sequence", "MH_01", "--out", str(out_dir),
                    "--overwrite")
    assert rc == 0 and EurocSequence(out_dir).images_present


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--sequence", "MH_1"], ("unknown synthetic sequence 'MH_1' (did you mean 'MH_01'?) "
                                  "(known: MH_01, MH_02, MH_03)")),
        (["--sequence", "MH_01", "--duration", "-1"], "--duration must be > 0 seconds, got -1.0"),
    ],
)
def test_synth_user_errors(tmp_path, capsys, monkeypatch, argv, message):
    install_fake_synth(monkeypatch)
    rc, _, err = _run(capsys, "data", "synth", "--out", str(tmp_path / "o"), *argv)
    assert rc == 1 and err == f"mrsim: error: {message}\n"
    assert not (tmp_path / "o").exists()


def test_data_help_lists_actions(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["data", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "synth" in out and "info" in out


def test_info_lines_is_plain_text(tmp_path):
    from mrsim.cli.data import info_lines

    seq, _ = write_tiny(tmp_path / "t")
    lines = info_lines(seq)  # works on an in-memory sequence too
    assert lines[0].startswith("sequence      TINY") and all(isinstance(x, str) for x in lines)
    assert np.all([len(x) > 12 for x in lines])
