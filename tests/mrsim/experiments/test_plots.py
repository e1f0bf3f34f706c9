"""Figures and the paper's tables, from results made by the fake runner."""

from __future__ import annotations

import io
import math

import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrsim.experiments.executor import run_sweep
from mrsim.experiments.plots import pareto_front, prepare, write_figures
from mrsim.experiments.sweep import load_sweep, plan_sweep
from mrsim.experiments.tables import (
    PAPER_RMSE_CM,
    bandwidth_table,
    paper_method,
    rmse_table,
)
from tests.mrsim.experiments.test_sweep_support import (  # noqa: F401 - fixture
    _links_checked_only_when_netmodels_exists,
    fake_runner,
    install_netmodels_shim,
    write_scenario,
    write_sweep,
)

STUDY = """\
base: tiny.yaml
axes:
  descriptor: [brief256, sift128]
  keyframe_rate: [2, 7]
  link: [64kbps, 512kbps, 2Mbps, unlimited]
  seed: [1, 2]
"""

PAPER = """\
base: mh123.yaml
runs:
  - {descriptor: brief256}
  - {descriptor: sift128}
  - {label: ccm-like, descriptor: orb256, keyframe_rate: 2, features.extra: 3000}
axes:
  scenario: [mh1.yaml, mh2.yaml, mh3.yaml, mh123.yaml]
  seed: [1, 2]
"""


def _sweep(tmp_path, body):
    plan = plan_sweep(load_sweep(write_sweep(tmp_path / "def", body)))
    run_sweep(plan, tmp_path / "out", workers=1, runner=fake_runner, progress=io.StringIO())
    return tmp_path / "out"


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    install_netmodels_shim()
    return _sweep(tmp_path_factory.mktemp("study"), STUDY)


def test_every_figure_is_written_as_png_and_svg(study, tmp_path):
    written = write_figures(study, tmp_path)
    names = {p.name for p in written}
    for fig in ("ate_vs_bandwidth", "online_ate_vs_bandwidth", "delivered_vs_bandwidth",
                "ate_heatmap", "pareto"):
        assert {f"{fig}.png", f"{fig}.svg"} <= names
    from PIL import Image

    with Image.open(tmp_path / "ate_vs_bandwidth.png") as im:
        assert im.width > 600 and im.height > 300
    svg = (tmp_path / "ate_vs_bandwidth.svg").read_text()
    for text in ("uplink capacity per robot (bit/s)", "final ATE RMSE", "keyframes 7 Hz",
                 "brief256", "sift128", "odometry only"):
        assert text in svg, text
    assert "keyframe rate (Hz)" in (tmp_path / "ate_heatmap.svg").read_text()
    assert "uplink used per robot (kbit/s)" in (tmp_path / "pareto.svg").read_text()


def test_a_single_bandwidth_gives_only_the_figures_that_make_sense(tmp_path):
    out = _sweep(tmp_path, "base: tiny.yaml\naxes:\n  descriptor: [brief256, sift128]\n"
                           "  link: [512kbps]\n  seed: [1, 2]\n")
    assert [p.name for p in write_figures(out, formats=("png",))] == ["pareto.png"]


def test_prepare_puts_unlimited_right_of_the_fastest_link_and_names_series(study):
    df = prepare(pd.read_csv(study / "results.csv"), ["descriptor", "link", "seed"])
    assert set(df["series"]) == {"brief256", "sift128"}
    unlimited = df[df["link"] == "unlimited"]["x"].unique()
    assert len(unlimited) == 1 and unlimited[0] > df[df["link"] == "2Mbps"]["x"].max()
    extra = pd.read_csv(study / "results.csv").assign(features=lambda d: [500, 1000] * (len(d) // 2))
    assert "brief256, features=1000" in set(prepare(extra, ["features"])["series"])


@given(st.lists(st.tuples(st.floats(0, 1e4), st.floats(0, 1e3)), max_size=40))
def test_the_pareto_front_is_exactly_the_undominated_points(points):
    front = pareto_front(points)

    def dominated(p):
        return any(q[0] <= p[0] and q[1] <= p[1] and q != p for q in points)

    for p in front:
        assert not dominated(p)
    for p in points:
        assert p in front or dominated(p) or any(q == p for q in front)
    assert [x for x, _ in front] == sorted(x for x, _ in front)


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    install_netmodels_shim()
    root = tmp_path_factory.mktemp("paper")
    for name, robots in (("mh1", ["mh1"]), ("mh2", ["mh2"]), ("mh3", ["mh3"]),
                         ("mh123", ["mh1", "mh2", "mh3"])):
        body = f"name: {name}\nrobots:\n" + "".join(f"  - {{name: {r}}}\n" for r in robots)
        write_scenario(root / "def", body, name=f"{name}.yaml")
    return _sweep(root, PAPER)


def test_the_rmse_table_has_the_papers_layout_and_values(paper):
    df = pd.read_csv(paper / "results.csv")
    table = rmse_table(df).set_index("row")
    assert list(table.index[:3]) == ["brief256", "ccm-like", "sift128"]
    brief = table.loc["brief256"]
    assert brief["paper_method"] == "MR-VINS"
    assert brief["mr_cm_paper"] == 9.91 and brief["mh3_cm_paper"] == 11.58
    ours = df[(df["descriptor"] == "brief256") & (df["label"].isna()) & (df["scenario"] == "mh2")]
    assert brief["mh2_cm"] == pytest.approx(ours["ate_rmse_m_joint"].mean() * 100)
    assert brief["sr_mean_cm"] == pytest.approx(
        (brief["mh1_cm"] + brief["mh2_cm"] + brief["mh3_cm"]) / 3)
    assert table.loc["ccm-like", "paper_method"] == "CCM-SLAM"
    assert math.isnan(table.loc["sift128", "mr_cm_paper"])  # the paper has no SIFT row
    not_run = table.loc["(not run)"]
    assert set(not_run["paper_method"]) == {"+HardNet", "+SOSNet", "+HyNet", "+Ours"}
    assert not_run.set_index("paper_method").loc["+Ours", "mr_cm_paper"] == PAPER_RMSE_CM["+Ours"][4]


def test_the_bandwidth_table_shows_kbit_and_kbyte_beside_the_paper(paper):
    table = bandwidth_table(pd.read_csv(paper / "results.csv")).set_index("row")
    brief = table.loc["brief256"]
    assert brief["keyframe_hz"] == 7 and brief["paper_keyframe_hz"] == 7
    assert brief["uplink_kB_s"] == pytest.approx(brief["uplink_kbit_s"] / 8)
    assert brief["paper_kB_s"] == 224 and brief["paper_kbit_s"] == 1792
    ccm = table.loc["ccm-like"]
    assert ccm["keyframe_hz"] == 2 and ccm["paper_kB_s"] == 350


def test_tables_are_written_as_markdown_and_csv_through_the_cli(paper, capsys):
    from mrsim.cli import main

    assert main(["plot", str(paper), "--tables", "--format", "png"]) == 0
    printed = capsys.readouterr().out
    assert "table_rmse.md" in printed and "pareto.png" in printed
    md = (paper / "table_rmse.md").read_text()
    assert "| SR MH1 (ours) | SR MH1 (paper) |" in md
    assert "ccm-like: emulated CCM-SLAM-like traffic profile, not CCM-SLAM itself" in md
    assert "| 6.15 |" in md
    bw = (paper / "table_bandwidth.md").read_text()
    assert 'paper "kb/s" read as kB/s' in bw and "| 224 | 1792 |" in bw
    assert len(pd.read_csv(paper / "table_bandwidth.csv")) == 3


def test_plot_refuses_an_unknown_format_and_a_folder_without_results(tmp_path, capsys):
    from mrsim.cli import main

    assert main(["plot", str(tmp_path), "--format", "pgn"]) == 1
    assert "did you mean 'png'" in capsys.readouterr().err
    assert main(["plot", str(tmp_path)]) == 1
    assert "no results.csv" in capsys.readouterr().err


def test_paper_methods_map_from_descriptor_names():
    assert paper_method("student64") == "+Ours"
    assert paper_method("hardnet64") == "+HardNet"
    assert paper_method("orb256") is None


def _frame(ate_m: list[float]) -> pd.DataFrame:
    n = len(ate_m)
    return pd.DataFrame({
        "series": ["a"] * n, "x": [64e3 * 4**i for i in range(n)],
        "link_rate_bps": [64e3 * 4**i for i in range(n)], "keyframe_rate_hz": [7.0] * n,
        "loss": [0.0] * n, "ate_rmse_m_joint": ate_m, "uplink_kbps": [50.0 * (i + 1) for i in range(n)],
    })


@pytest.mark.parametrize("ate_m, log", [([0.6, 0.1, 0.04, 0.035], True), ([0.06, 0.05, 0.04, 0.035], False)])
def test_ate_axes_turn_logarithmic_only_for_a_wide_span(ate_m, log):
    import matplotlib.pyplot as plt

    from mrsim.experiments.plots import bandwidth_lines, pareto

    df = _frame(ate_m)
    for fig in (bandwidth_lines(df, "ate_rmse_m_joint", "ATE (cm)", log_y="auto"), pareto(df)):
        assert fig.axes[0].get_yscale() == ("log" if log else "linear")
        plt.close(fig)


def test_series_names_leave_out_keys_a_run_does_not_set(study):
    df = pd.read_csv(study / "results.csv")
    df["features.extra"] = [3000.0] + [float("nan")] * (len(df) - 1)
    names = set(prepare(df, ["features.extra"])["series"])
    assert not any("nan" in n for n in names)
    assert any(n.endswith("features.extra=3000") for n in names)


def test_a_labelled_configuration_is_named_by_its_label_alone(study):
    df = pd.read_csv(study / "results.csv")
    df["label"] = ["big-keyframes" if d == "sift128" else "" for d in df["descriptor"]]
    df["features.extra"] = [3000.0 if d == "sift128" else float("nan") for d in df["descriptor"]]
    assert set(prepare(df, ["features.extra"])["series"]) == {"brief256", "big-keyframes"}


def test_pareto_has_one_panel_per_scenario_in_sweep_order(paper):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mrsim.experiments.plots import pareto

    fig = pareto(prepare(pd.read_csv(paper / "results.csv"), ["scenario", "seed"]))
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert [ax.get_title() for ax in panels] == ["mh1", "mh2", "mh3", "mh123"]
    for ax in panels:  # each panel holds its own scenario's 3 configurations and its own front
        assert sum(len(c.get_offsets()) for c in ax.collections) == 3
        assert len([ln for ln in ax.lines if len(ln.get_xdata())]) == 1  # legend swatches are empty
    plt.close(fig)


def test_world_appearances_get_panels_of_their_own(tmp_path):
    """Runs in different worlds are never averaged into one series: one panel per appearance."""
    import pandas as pd

    from mrsim.experiments.plots import appearances, bandwidth_lines, pareto, prepare

    rows = []
    for world, ate in (("hard", 0.09), ("easy", 0.04), ("euroc", 0.06)):
        for rate, kbps in ((128e3, 120.0), (float("inf"), 900.0)):
            rows.append({"descriptor": "brief256", "world.appearance": world, "seed": 1,
                         "link_rate_bps": rate, "keyframe_rate_hz": 7.0,
                         "ate_rmse_m_joint": ate, "uplink_kbps": kbps, "label": ""})
    df = prepare(pd.DataFrame(rows), ["world.appearance"])
    assert appearances(df) == ["easy", "euroc", "hard"]
    assert set(df["series"]) == {"brief256"}
    fig = bandwidth_lines(df, "ate_rmse_m_joint", "ATE")
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert titles == ["world easy, keyframes 7 Hz", "world euroc, keyframes 7 Hz",
                      "world hard, keyframes 7 Hz"]
    lines = [ax.get_lines() for ax in fig.axes if ax.get_title()]
    ys = [sorted(set(line.get_ydata()[0] for line in ls if len(line.get_ydata()))) for ls in lines]
    assert ys[0][0] == pytest.approx(4.0) and ys[2][0] == pytest.approx(9.0)
    fig = pareto(df)
    assert [ax.get_title() for ax in fig.axes[:3]] == ["world easy", "world euroc", "world hard"]
