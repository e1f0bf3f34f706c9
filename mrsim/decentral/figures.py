"""The mesh of a decentralised run in one figure (``mesh.png`` in the run folder):

1. who can talk to whom over time: one row per pair of nodes, a bar while in range;
2. the connected components over time: one row per robot, coloured by its component's
   optimiser (the lowest robot id of the component);
3. bytes relayed per relay node per second (routed hops of others' messages);
4. per robot, the error of where it believes its team is now (``beliefs.csv``).

``python -m mrsim.decentral.figures RUN_DIR`` writes it for a finished run.
"""

from __future__ import annotations

import sys
from pathlib import Path

from mrsim.atomic import atomic_write


def _read(run_dir: Path, name: str):
    import pandas as pd

    p = run_dir / name
    if not p.is_file():
        return None
    try:
        return pd.read_csv(p)
    except pd.errors.EmptyDataError:
        return None


def write_mesh_figure(run_dir: str | Path, out: str | Path | None = None) -> Path | None:
    """``mesh.png`` of a decentralised run; None when the run has no mesh files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    contacts = _read(run_dir, "mesh_contacts.csv")
    comps = _read(run_dir, "components.csv")
    beliefs = _read(run_dir, "beliefs.csv")
    relayed = _read(run_dir, "relayed.csv")
    if contacts is None or comps is None or beliefs is None:
        return None
    robots = list(dict.fromkeys(beliefs["robot"]))
    end = float(beliefs["t_s"].max())
    colours = plt.get_cmap("tab10")
    colour = {r: colours(i % 10) for i, r in enumerate(robots)}
    fig, axes = plt.subplots(4, 1, figsize=(8, 9.5), sharex=True,
                             gridspec_kw={"height_ratios": [1.4, 1, 1, 1.3]})
    ax = axes[0]
    pairs = sorted({(a, b) for a, b in zip(contacts["a"], contacts["b"])})
    for i, (a, b) in enumerate(pairs):
        sel = contacts[(contacts["a"] == a) & (contacts["b"] == b)]
        ax.broken_barh(list(zip(sel["t_start_s"], sel["t_end_s"] - sel["t_start_s"])),
                       (i - 0.35, 0.7), color="0.35")
    ax.set_yticks(range(len(pairs)), [f"{a}-{b}" for a, b in pairs], fontsize=8)
    ax.set_ylim(-0.7, max(len(pairs), 1) - 0.3)
    ax.set_title("who can talk to whom (in radio range)", fontsize=10)
    ax = axes[1]
    t_next = list(comps["t_s"].drop_duplicates()) + [end]
    starts = dict(zip(t_next[:-1], t_next[1:]))
    for t, members, opt in zip(comps["t_s"], comps["members"], comps["optimiser"]):
        for name in str(members).split():
            if name in robots:
                ax.broken_barh([(t, starts[t] - t)], (robots.index(name) - 0.35, 0.7),
                               color=colour.get(opt, "0.7"))
    ax.set_yticks(range(len(robots)), robots, fontsize=8)
    ax.set_title("components over time (colour: the robot that optimises it)", fontsize=10)
    ax = axes[2]
    if relayed is not None and len(relayed):
        for relay, g in relayed.groupby("relay", sort=True):
            ax.bar(g["t_s"] + 0.5, g["bytes"] / 1000, width=1.0, alpha=0.6,
                   color=colour.get(relay, "0.4"), label=relay)
        ax.legend(fontsize=8, loc="upper right", title="relay", title_fontsize=8)
    else:
        ax.text(0.5, 0.5, "no message was relayed", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_ylabel("kB relayed / s")
    ax.set_title("relayed traffic (routed through a relay)", fontsize=10)
    ax = axes[3]
    for r in robots:
        g = beliefs[beliefs["robot"] == r]
        ax.plot(g["t_s"], g["team_ate_m"], color=colour[r], label=r)
    ax.set_ylabel("team error (m)")
    ax.set_xlabel("simulation time (s)")
    ax.set_title("what each robot believes about the team: error of where its map's robots "
                 "are now", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_xlim(0, end)
    fig.tight_layout()
    path = Path(out) if out is not None else run_dir / "mesh.png"
    atomic_write(path, lambda f: fig.savefig(f, dpi=110, format="png"))
    plt.close(fig)
    return path


if __name__ == "__main__":  # pragma: no cover - thin CLI
    for d in sys.argv[1:]:
        print(write_mesh_figure(d) or f"{d}: no mesh files (not a decentralised run)")
