"""The teaching report: a self-contained page from a run folder (made up by write_fake_run)."""

from __future__ import annotations

import base64
import io
import re

import numpy as np
import pandas as pd
import pytest

from mrsim.errors import MrsimError
from mrsim.experiments.report import write_report
from mrsim.experiments.report.data import (
    accepted_loops,
    binned_rates,
    keyframe_latency_s,
    load_run,
)
from tests.mrsim.experiments.test_sweep_support import write_fake_run

DATA_URI = re.compile(r"src='data:(image/[a-z]+);base64,([A-Za-z0-9+/=]+)'")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return write_fake_run(tmp_path_factory.mktemp("run") / "run", robots=("r1", "r2", "r3"))


def test_the_report_is_one_self_contained_page_with_every_section(run_dir):
    from PIL import Image

    page = write_report(run_dir, max_frames=12)
    assert page == run_dir / "report.html"
    text = page.read_text()
    for heading in ("Summary", "Trajectories", "The run, animated", "Links", "Keyframe latency"):
        assert f"<h2>{heading}</h2>" in text
    assert "Not recorded" not in text
    assert not re.search(r"(src|href)=['\"](?!data:)", text), "everything must be inlined"
    images = DATA_URI.findall(text)
    assert [mime for mime, _ in images] == ["image/png", "image/gif", "image/png", "image/png"]
    for mime, payload in images:
        with Image.open(io.BytesIO(base64.b64decode(payload))) as im:
            assert im.width > 300
            if mime == "image/gif":
                assert im.n_frames == 12
    assert "<td>0.035</td><td>3.5</td>" in text  # joint final ATE, m and cm
    assert "<td>MH_02</td>" in text and "1Mbps" in text


def test_a_run_without_timeline_or_messages_still_gets_a_page(tmp_path):
    run = write_fake_run(tmp_path / "run")
    (run / "link_timeline.csv").unlink()
    (run / "messages.csv").unlink()
    text = write_report(run, tmp_path / "page.html").read_text()
    assert text.count("Not recorded in this run.") == 3  # animation, links, latency
    assert len(DATA_URI.findall(text)) == 1  # the trajectories


def test_estimates_are_aligned_for_display(run_dir):
    data = load_run(run_dir)
    for robot, tr in data.trajectories.items():
        gt = tr["gt"][1]
        raw_odom = np.loadtxt(run_dir / "trajectories" / f"{robot}_odom.tum")[:, 1:4]
        aligned = np.sqrt(np.mean(np.sum((tr["odom"][1] - gt) ** 2, axis=1)))
        raw = np.sqrt(np.mean(np.sum((raw_odom - gt) ** 2, axis=1)))
        assert aligned < 0.5 < raw  # odometry lives in its own frame until aligned
        assert np.sqrt(np.mean(np.sum((tr["final"][1] - gt) ** 2, axis=1))) < 0.1


def test_accepted_loops_get_their_keyframes_positions(run_dir):
    data = load_run(run_dir)
    loops = accepted_loops(data)
    assert len(loops) == 5 and (loops["accepted"] == 1).all()
    false = loops[loops["true_loop"] == 0].iloc[0]
    inter = loops[(loops["kind"] == "inter") & (loops["true_loop"] == 1)]
    far = np.hypot(false["xa"] - false["xb"], false["ya"] - false["yb"])
    near = np.hypot(inter["xa"] - inter["xb"], inter["ya"] - inter["yb"])
    assert far > 1.0 and (near < far).all()


def test_latency_counts_from_keyframe_creation(run_dir):
    data = load_run(run_dir)
    lat = keyframe_latency_s(data)
    made = data.keyframes.set_index(["robot", "kf_id"])["t_s"]
    row = lat.iloc[0]
    assert row["latency_s"] == pytest.approx(row["t_delivered_s"] - made[row["robot"], row["id"]])
    assert (lat["latency_s"] > 0).all() and lat["t_delivered_s"].notna().all()


def test_binned_rates_turn_cumulative_bytes_into_kbit_per_second():
    t = np.arange(0.0, 10.01, 0.25)
    timeline = pd.DataFrame({
        "robot": "a", "direction": "up", "t_s": t, "queue_bytes": 0,
        "offered_bytes": 2000 * t, "delivered_bytes": 1000 * t, "dropped_bytes": 500 * t,
    })
    rates = binned_rates(timeline, bin_s=1.0)
    assert np.allclose(rates["offered_kbps"], 16.0)
    assert np.allclose(rates["delivered_kbps"], 8.0)
    assert np.allclose(rates["dropped_kbps"], 4.0)
    assert len(rates) == 10


def test_cli_report_writes_the_page_and_refuses_a_folder_that_is_not_a_run(run_dir, tmp_path,
                                                                           capsys):
    from mrsim.cli import main

    out = tmp_path / "r.html"
    assert main(["report", str(run_dir), "--out", str(out), "--no-animation"]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert "image/gif" not in out.read_text()
    assert main(["report", str(tmp_path)]) == 1
    assert "no summary.json" in capsys.readouterr().err
    with pytest.raises(MrsimError):
        write_report(tmp_path)
