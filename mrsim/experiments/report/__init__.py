"""The teaching report of one run: ``RUN_DIR/report.html``, one self-contained page.

It shows the trajectories (ground truth, odometry, final) with the accepted loops, inter-robot
loops highlighted; per-link timelines (offered vs delivered rate, queue, drops); a histogram of
keyframe latency; the summary tables; and a GIF of the robots and their messages over time.
Images are inlined as base64, so the page can be mailed or put on a slide as it is.
"""

from __future__ import annotations

from pathlib import Path


def write_report(run_dir: str | Path, out: str | Path | None = None, *, animation: bool = True,
                 max_frames: int = 120) -> Path:
    """Write the report of a finished run folder; returns the page's path."""
    import tempfile

    import matplotlib

    matplotlib.use("Agg")
    from mrsim.atomic import atomic_write_text
    from mrsim.experiments.report.animation import write_animation
    from mrsim.experiments.report.data import load_run
    from mrsim.experiments.report.figures import (
        latency_figure,
        link_figure,
        png_bytes,
        trajectory_figure,
    )
    from mrsim.experiments.report.page import render

    data = load_run(run_dir)
    images: dict[str, tuple[bytes, str] | None] = {}
    for key, make in (("trajectories", trajectory_figure), ("links", link_figure),
                      ("latency", latency_figure)):
        fig = make(data)
        images[key] = (png_bytes(fig), "image/png") if fig is not None else None
    images["animation"] = None
    if animation:
        with tempfile.TemporaryDirectory(prefix="mrsim-report-") as tmp:
            gif = write_animation(data, Path(tmp) / "run.gif", max_frames=max_frames)
            if gif is not None:
                images["animation"] = (gif.read_bytes(), "image/gif")
    if data.summary.extra.get("architecture") == "decentralised":
        from mrsim.decentral.figures import write_mesh_figure

        with tempfile.TemporaryDirectory(prefix="mrsim-report-") as tmp:
            png = write_mesh_figure(run_dir, Path(tmp) / "mesh.png")
            images["mesh"] = (png.read_bytes(), "image/png") if png is not None else None
    path = Path(out) if out else Path(run_dir) / "report.html"
    atomic_write_text(path, render(data.summary, images))
    return path
