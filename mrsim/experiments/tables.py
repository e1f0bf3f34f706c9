"""The seed paper's two SLAM tables, in its layout, with its published values beside ours.

Paper: Guo, Hu, Bao, Zhang, "Descriptor Distillation for Efficient Multi-Robot SLAM".

- RMSE table: trajectory RMSE (cm) of single-robot runs on MH1, MH2, MH3, their mean, and the
  three-robot run on MH1-3 (merged map), one row per descriptor (``experiments/paper.yaml``).
- Bandwidth table: keyframe message frequency (Hz) and bandwidth. The paper writes "kb/s";
  mrsim reads it as kilobytes per second (see docs/ARCHITECTURE.md) and shows ours in kbit/s
  and kB/s.

Rows are named by a run's label when it has one, else by its descriptor; :func:`paper_method`
maps them onto the paper's methods. The ``ccm-like`` row is an emulated CCM-SLAM-like traffic
profile (ORB keyframes with more features and map points at 2 Hz), not CCM-SLAM itself.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from mrsim.atomic import atomic_write_text
from mrsim.experiments.store import COLUMNS as COL
from mrsim.experiments.store import labels, read_results

CM_PER_M = 100.0
KBIT_PER_KBYTE = 8.0
SR_SEQUENCES = ("MH1", "MH2", "MH3")

# RMSE (cm): SR-SLAM MH1, MH2, MH3, SR mean, MR-SLAM MH1-3 (the paper's SLAM table)
PAPER_RMSE_CM: dict[str, tuple[float, float, float, float, float]] = {
    "MR-VINS": (6.15, 5.88, 11.58, 7.87, 9.91),
    "+HardNet": (7.20, 5.91, 9.15, 7.42, 7.18),
    "+SOSNet": (6.59, 4.94, 9.06, 6.83, 7.19),
    "+HyNet": (6.48, 5.44, 8.43, 6.78, 7.08),
    "+Ours": (6.26, 4.14, 9.41, 6.60, 6.94),
    "CCM-SLAM": (6.10, 8.10, 4.80, 6.33, 7.70),
}
# keyframe message frequency (Hz) and bandwidth ("kb/s", read as kB/s)
PAPER_BANDWIDTH: dict[str, tuple[float, float]] = {
    "CCM-SLAM": (2.0, 350.0),
    "MR-VINS": (7.0, 224.0),
    "+Ours": (7.0, 119.0),
}
CCM_LABEL = "ccm-like"
CCM_NOTE = "emulated CCM-SLAM-like traffic profile, not CCM-SLAM itself"
_PREFIXES = (("brief", "MR-VINS"), ("hardnet", "+HardNet"), ("sosnet", "+SOSNet"),
             ("hynet", "+HyNet"), ("student", "+Ours"), (CCM_LABEL, "CCM-SLAM"))
_ORDER = [m for _, m in _PREFIXES]


def paper_method(name: str) -> str | None:
    """The paper's method that a row (descriptor or label) stands in for, if any."""
    for prefix, method in _PREFIXES:
        if str(name).startswith(prefix):
            return method
    return None


def _row_names(df):
    label = labels(df)
    return label.where(label != "", df[COL.descriptor].astype(str))


def _order(names: Sequence[str]) -> list[str]:
    def key(name: str):
        method = paper_method(name)
        return (_ORDER.index(method) if method else len(_ORDER), name)

    return sorted(set(names), key=key)


def _stats(values) -> tuple[float, float, int]:
    values = [float(v) for v in values if not math.isnan(float(v))]
    if not values:
        return math.nan, math.nan, 0
    mean = sum(values) / len(values)
    std = (sum((v - mean) ** 2 for v in values) / (len(values) - 1)) ** 0.5 if len(values) > 1 else 0.0
    return mean, std, len(values)


def rmse_table(df, *, sr_scenarios: Sequence[str] = ("mh1", "mh2", "mh3"),
               mr_scenario: str = "mh123", metric: str = COL.ate_rmse_m_joint):
    """One row per descriptor: ours (mean, std over seeds) and the paper's, in cm."""
    import pandas as pd

    df = df.assign(row=_row_names(df))
    columns = [*(s.lower() for s in SR_SEQUENCES), "sr_mean", "mr"]
    out = []
    for name in _order(df["row"]):
        sub = df[df["row"] == name]
        method = paper_method(name)
        rec: dict = {"row": name, "paper_method": method or "", "seeds": 0}
        means = []
        for col, scenario in zip(columns, [*sr_scenarios, None, mr_scenario]):
            if col == "sr_mean":
                mean = sum(means) / len(means) if len(means) == len(sr_scenarios) else math.nan
                std = math.nan
            else:
                mean, std, n = _stats(sub.loc[sub[COL.scenario] == scenario, metric] * CM_PER_M)
                rec["seeds"] = max(rec["seeds"], n)
                if col != "mr" and n:
                    means.append(mean)
            rec[f"{col}_cm"], rec[f"{col}_cm_std"] = mean, std
        paper = PAPER_RMSE_CM.get(method or "")
        for col, value in zip(columns, paper or [math.nan] * len(columns)):
            rec[f"{col}_cm_paper"] = value
        out.append(rec)
    ran = {r["paper_method"] for r in out}
    for method in _ORDER:  # the paper's rows we did not run, for reference
        if method not in ran:
            rec = {"row": "(not run)", "paper_method": method, "seeds": 0}
            for col, value in zip(columns, PAPER_RMSE_CM[method]):
                rec.update({f"{col}_cm": math.nan, f"{col}_cm_std": math.nan,
                            f"{col}_cm_paper": value})
            out.append(rec)
    return pd.DataFrame(out)


def bandwidth_table(df, *, scenario: str = "mh123"):
    """Per descriptor: keyframe rate and per-robot uplink (kbit/s and kB/s) beside the paper's."""
    import pandas as pd

    df = df[df[COL.scenario] == scenario].assign(row=lambda d: _row_names(d))
    out = []
    for name in _order(df["row"]):
        sub = df[df["row"] == name]
        method = paper_method(name)
        kbps, kbps_std, n = _stats(sub[COL.uplink_kbps])
        hz, _, _ = _stats(sub[COL.keyframe_rate_hz])
        paper_hz, paper_kBps = PAPER_BANDWIDTH.get(method or "", (math.nan, math.nan))
        out.append({
            "row": name, "paper_method": method or "", "seeds": n, "keyframe_hz": hz,
            "uplink_kbit_s": kbps, "uplink_kbit_s_std": kbps_std,
            "uplink_kB_s": kbps / KBIT_PER_KBYTE, "paper_keyframe_hz": paper_hz,
            "paper_kB_s": paper_kBps, "paper_kbit_s": paper_kBps * KBIT_PER_KBYTE,
        })
    return pd.DataFrame(out)


# --- Markdown --------------------------------------------------------------------------


def _num(value, std=None, digits: int = 2) -> str:
    if value is None or math.isnan(value):
        return "—"
    text = f"{value:.{digits}f}"
    return text + (f" ± {std:.{digits}f}" if std is not None and std > 0 else "")


def _markdown(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _display_name(row) -> str:
    if row["row"] == CCM_LABEL:
        return f"{CCM_LABEL}: {CCM_NOTE}"
    return str(row["row"])


def rmse_markdown(table) -> str:
    header = ["descriptor", "paper method"]
    for col in ("SR MH1", "SR MH2", "SR MH3", "SR mean", "MR MH1-3"):
        header += [f"{col} (ours)", f"{col} (paper)"]
    rows = []
    for _, r in table.iterrows():
        cells = [_display_name(r), r["paper_method"] or "—"]
        for col in ("mh1", "mh2", "mh3", "sr_mean", "mr"):
            cells += [_num(r[f"{col}_cm"], r[f"{col}_cm_std"]), _num(r[f"{col}_cm_paper"])]
        rows.append(cells)
    seeds = int(table["seeds"].max()) if len(table) else 0
    return (
        "Trajectory RMSE (cm) after SE(3) alignment. SR: one robot per sequence; MR: three "
        "robots on MH1-3, merged map.\n\n" + _markdown(header, rows) +
        f"\n\nOurs: mean ± standard deviation over up to {seeds} seeds (synthetic stand-ins "
        "unless real EuRoC folders were given). Paper: Guo, Hu, Bao, Zhang, \"Descriptor "
        "Distillation for Efficient Multi-Robot SLAM\".\n"
    )


def bandwidth_markdown(table) -> str:
    header = ["descriptor", "paper method", "keyframes (Hz)", "uplink kbit/s (ours)",
              "uplink kB/s (ours)", "keyframes (Hz, paper)", "paper \"kb/s\" read as kB/s",
              "paper as kbit/s"]
    rows = [[
        _display_name(r), r["paper_method"] or "—", _num(r["keyframe_hz"], digits=0),
        _num(r["uplink_kbit_s"], r["uplink_kbit_s_std"], digits=0),
        _num(r["uplink_kB_s"], digits=1), _num(r["paper_keyframe_hz"], digits=0),
        _num(r["paper_kB_s"], digits=0), _num(r["paper_kbit_s"], digits=0),
    ] for _, r in table.iterrows()]
    return (
        "Keyframe message frequency and per-robot uplink bandwidth (three robots, MH1-3).\n\n"
        + _markdown(header, rows) +
        "\n\nThe paper writes \"kb/s\"; mrsim reads it as kilobytes per second "
        "(docs/ARCHITECTURE.md), "
        "so its 224 compares with our kB/s column.\n"
    )


def write_tables(results_dir: str | Path, out_dir: str | Path | None = None, *, df=None,
                 sr_scenarios: Sequence[str] = ("mh1", "mh2", "mh3"),
                 mr_scenario: str = "mh123") -> list[Path]:
    """``table_rmse.{md,csv}`` and ``table_bandwidth.{md,csv}`` in ``out_dir``."""
    results_dir = Path(results_dir)
    out_dir = Path(out_dir) if out_dir else results_dir
    df = read_results(results_dir) if df is None else df
    rmse = rmse_table(df, sr_scenarios=sr_scenarios, mr_scenario=mr_scenario)
    bandwidth = bandwidth_table(df, scenario=mr_scenario)
    written = []
    for name, table, markdown in (("table_rmse", rmse, rmse_markdown(rmse)),
                                  ("table_bandwidth", bandwidth, bandwidth_markdown(bandwidth))):
        atomic_write_text(out_dir / f"{name}.md", markdown)
        atomic_write_text(out_dir / f"{name}.csv", table.to_csv(index=False))
        written += [out_dir / f"{name}.md", out_dir / f"{name}.csv"]
    return written
