"""Feedback without a terminal: stage lines, paced progress lines with time left, ``--quiet``."""

from __future__ import annotations

import io
import time

from mrsim.experiments.progress import Progress
from mrsim.feedback import Feedback, format_eta


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_stage_lines_carry_the_time_since_the_start():
    clock, out = FakeClock(), io.StringIO()
    fb = Feedback(out, clock=clock)
    clock.t += 2.5
    fb.stage("preparing 2 robots")
    assert out.getvalue() == "[    2.5 s] preparing 2 robots\n"


def test_counter_lines_are_paced_and_estimate_the_time_left():
    clock, out = FakeClock(), io.StringIO()
    fb = Feedback(out, clock=clock, interval_s=10.0)
    progress = fb.counter("features (orb32)", "keyframes", note=" of 300 not in the cache")
    progress(0, 200)
    for done in range(1, 200):
        clock.t += 0.5  # 2 keyframes/s
        progress(done, 200)
    clock.t += 0.5
    progress(200, 200)
    lines = out.getvalue().splitlines()
    assert lines[0].endswith("features (orb32): 200 keyframes of 300 not in the cache")
    assert lines[-1].endswith("features (orb32): 200/200 keyframes done in 100.0 s, "
                              "2.0 keyframes/s")
    middle = lines[1:-1]
    assert len(middle) == 9  # one every 10 s of a 100 s count, not one per keyframe
    assert middle[0].endswith("features (orb32): 20/200 keyframes (10 %), 2.0 keyframes/s, "
                              "about 1m30s left")


def test_quiet_or_a_terminal_prints_nothing():
    for out, quiet in ((io.StringIO(), True), (Terminal(), False)):
        fb = Feedback(out, quiet=quiet)
        fb.stage("x")
        fb.counter("y", "frames")(0, 3)
        with fb.working("z"):
            pass
        assert out.getvalue() == ""


def test_a_long_stage_says_it_is_still_working():
    out = io.StringIO()
    fb = Feedback(out, interval_s=0.05)
    with fb.working("simulating 2 robots"):
        time.sleep(0.3)
    lines = out.getvalue().splitlines()
    assert lines[0].endswith("] simulating 2 robots")
    assert any("still simulating 2 robots" in line for line in lines[1:-1])
    assert "simulating 2 robots: done in" in lines[-1]
    n = len(lines)
    time.sleep(0.15)
    assert len(out.getvalue().splitlines()) == n  # the heartbeat stopped with the stage


def test_format_eta():
    assert [format_eta(x) for x in (None, 42, 185, 3720)] == ["?", "42s", "3m05s", "1h02m"]


def test_a_sweep_without_a_finished_run_says_it_is_still_running():
    out = io.StringIO()
    bar = Progress(5, done=1, stream=out, heartbeat_s=0.05)
    time.sleep(0.3)
    bar.close()
    lines = out.getvalue().splitlines()
    assert lines[0] == "sweep: 5 runs, 1 already finished, 4 to run"
    assert any(line.startswith("[1/5] still running:") for line in lines[1:])
    n = len(lines)
    time.sleep(0.15)
    assert len(out.getvalue().splitlines()) == n  # closed: no more lines


def test_cli_sweep_prints_progress_lines_on_a_pipe_and_none_with_quiet(tmp_path, monkeypatch,
                                                                      capsys):
    from mrsim.cli import main
    from mrsim.experiments import executor
    from tests.mrsim.experiments.test_sweep_support import fake_runner, write_sweep

    monkeypatch.setattr(executor, "scenario_runner", fake_runner)
    grid = "base: tiny.yaml\naxes:\n  link: [64kbps, unlimited]\n  seed: [1]\n"
    sweep = write_sweep(tmp_path / "def", grid)
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "a"), "--workers", "1"]) == 0
    err = capsys.readouterr().err  # pytest's capture is not a terminal
    assert "sweep: 2 runs, 0 already finished, 2 to run" in err and "[2/2] ok" in err
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "b"), "--workers", "1",
                 "--quiet"]) == 0
    out = capsys.readouterr()
    assert out.err == "" and "2 finished now" in out.out
