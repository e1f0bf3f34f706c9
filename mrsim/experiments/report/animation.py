"""An animated GIF of a run: robots moving (top view), their messages flying to the server
(keyframes as dots, global signatures as triangles, odometry as small points), corrections
(diamonds) and requests (grey squares) flying back, lost messages, and loops as the server
accepts them. A decentralised run (its folder has the mesh files) has no server: the
animation draws who can talk to whom, the components and the messages along their mesh paths
instead (``mrsim.experiments.report.mesh_layer``).

A message is drawn travelling from its sender to its receiver between sending and delivery;
one faster than a frame is shown for one and a half frames, so that it stays visible.

Frames are blitted: the axes, ticks and legend are drawn once and only the moving artists are
redrawn per frame (matplotlib's PillowWriter redraws the whole figure for every frame, about
four times slower here); Pillow writes the GIF.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mrsim.atomic import atomic_path
from mrsim.experiments.report.data import RunData, accepted_loops
from mrsim.experiments.report.figures import LOOP_STYLES, robot_colours
from mrsim.recorder import UPLINK_KINDS

# message kind -> (marker, size, legend label); uplink kinds take their robot's colour
KIND_MARKERS = {
    "keyframe": ("o", 14, "keyframe"), "global": ("^", 12, "global signature"),
    "odometry": (".", 10, "odometry"), "correction": ("D", 18, "correction"),
    "request": ("s", 16, "request"),
    # a decentralised run's own kinds
    "hello": (".", 8, "hello (gossip)"), "loop": ("*", 30, "verified loop"),
    "relay": ("v", 12, "gossip forwarded"),
}

LOST_SHOWN_S = 1.5  # how long a lost message's cross stays on screen (simulation seconds)


def robot_paths(data: RunData) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """robot -> (t_s, xy) over simulation time, from keyframes.csv ground-truth positions."""
    kf = data.keyframes
    out = {}
    for robot in data.robots:
        g = kf[kf["robot"] == robot].sort_values("t_s")
        if len(g):
            out[robot] = (g["t_s"].to_numpy(dtype=float), g[["gt_x", "gt_y"]].to_numpy(dtype=float))
    return out


def position_at(path: tuple[np.ndarray, np.ndarray], t_s) -> np.ndarray:
    t, xy = path
    t_s = np.atleast_1d(np.asarray(t_s, dtype=float))
    return np.column_stack([np.interp(t_s, t, xy[:, 0]), np.interp(t_s, t, xy[:, 1])])


def flights(data: RunData, paths, server_xy: np.ndarray, min_flight_s: float):
    """Messages as arrays: start/end time, start/end position, kind, delivered (bool)."""
    m = data.messages
    m = m[m["t_sent_s"].notna() & m["robot"].isin(list(paths))]
    t0 = m["t_sent_s"].to_numpy(dtype=float)
    t1 = m["t_delivered_s"].to_numpy(dtype=float)
    delivered = np.isfinite(t1)
    up = m["kind"].isin(list(UPLINK_KINDS)).to_numpy()
    robot_xy = np.zeros((len(m), 2))
    for robot, path in paths.items():
        sel = (m["robot"] == robot).to_numpy()
        when = np.where(up[sel], t0[sel], np.where(delivered[sel], t1[sel], t0[sel]))
        robot_xy[sel] = position_at(path, when)
    start = np.where(up[:, None], robot_xy, server_xy)
    end = np.where(up[:, None], server_xy, robot_xy)
    t1_shown = np.where(delivered, np.maximum(t1, t0 + min_flight_s), t0 + LOST_SHOWN_S)
    return {"t0": t0, "t1": t1_shown, "t_arrive": t1, "start": start, "end": end, "up": up,
            "delivered": delivered, "robot": m["robot"].to_numpy(),
            "kind": m["kind"].astype(str).to_numpy()}


def write_animation(data: RunData, path: str | Path, *, max_frames: int = 120, fps: int = 10,
                    dpi: int = 96) -> Path | None:
    """Write the GIF; ``None`` when the run has no keyframes.csv or messages.csv."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from PIL import Image

    from mrsim.experiments.report.mesh_layer import MeshLayer, node_positions
    from mrsim.experiments.report.mesh_timeline import load_mesh

    if data.keyframes is None or data.messages is None:
        return None
    paths = robot_paths(data)
    if not paths:
        return None
    mesh = load_mesh(data.run_dir)
    radios = mesh.radios if mesh is not None else {}
    allxy = np.vstack([xy for _, xy in paths.values()] + [p[:2] for p in radios.values()])
    lo, hi = allxy.min(axis=0), allxy.max(axis=0)
    span = max(float((hi - lo).max()), 1.0)
    server_xy = (np.array([hi[0] + 0.18 * span, hi[1] + 0.05 * span]) if mesh is None
                 else hi.copy())  # no server: the view ends at the nodes
    end_s = float(data.summary.sim_duration_s or max(t[-1] for t, _ in paths.values()))
    times = np.linspace(0.0, end_s, max(2, min(max_frames, int(end_s * fps) + 1)))
    frame_s = float(times[1] - times[0])
    fl = flights(data, paths, server_xy, 1.5 * frame_s) if mesh is None else None
    loops = accepted_loops(data)
    colour = robot_colours(data.robots)

    xlim = (lo[0] - 0.08 * span, server_xy[0] + 0.1 * span)
    ylim = (lo[1] - 0.08 * span, max(hi[1], server_xy[1]) + 0.2 * span)
    aspect = (ylim[1] - ylim[0]) / (xlim[1] - xlim[0])
    size = (6.4, max(3.0, 5.6 * aspect + 1.0)) if aspect < 0.9 else (max(3.6, 5.2 / aspect + 1.4), 6.2)
    if mesh is not None:  # room on the right for the per-node table
        size = (size[0] + 2.6, size[1])
    fig, ax = plt.subplots(figsize=size, dpi=dpi)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if mesh is None:
        ax.plot(*server_xy, marker="s", markersize=12, color="0.15")
        ax.annotate("server", server_xy, xytext=(0, 9), textcoords="offset points",
                    ha="center")
    trails, heads = {}, {}
    for robot in paths:
        trails[robot], = ax.plot([], [], color=colour[robot], linewidth=1.2, alpha=0.7)
        heads[robot], = ax.plot([], [], marker="o", markersize=8, color=colour[robot],
                                linestyle="none", label=robot)
    layer = (MeshLayer(ax, mesh, paths, colour, 1.5 * frame_s, KIND_MARKERS, LOST_SHOWN_S,
                       lambda t: node_positions(paths, radios, position_at, t))
             if mesh is not None else None)
    kinds_here = [k for k in KIND_MARKERS if fl is not None and k in set(fl["kind"])]
    dots = {}
    for kind in kinds_here:
        marker, size_pt, label = KIND_MARKERS[kind]
        colour_kw = {} if kind in UPLINK_KINDS else {
            "color": "black" if kind == "correction" else "0.55"}
        dots[kind] = ax.scatter([], [], s=size_pt, marker=marker, zorder=6, **colour_kw,
                                label=None if kind in UPLINK_KINDS else label)
        if kind in UPLINK_KINDS:  # legend entry in a neutral colour
            ax.scatter([], [], s=size_pt, marker=marker, color="0.35", label=label)
    lost = ax.scatter([], [], s=40, marker="x", color="#d62728", zorder=7,
                      label="lost message" if layer is None else None)
    loop_lines = LineCollection([], zorder=5)
    ax.add_collection(loop_lines)
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top")
    if loops is not None and len(loops):
        kinds = {"false" if not int(v) else k for k, v in zip(loops["kind"], loops["true_loop"])}
        for kind, (label, c, width, style) in LOOP_STYLES.items():
            if kind in kinds:
                ax.plot([], [], color=c, linewidth=width, linestyle=style, label=label.split(" (")[0])
    legend = fig.legend(loc="lower center", ncol=4, fontsize=8, frameon=False,
                        handletextpad=0.3, columnspacing=1.0)
    rows = -(-len(legend.get_texts()) // 4)
    fig.tight_layout(rect=(0, (0.2 * rows + 0.08) / fig.get_figheight(),
                           1 if layer is None else 0.68, 1))
    empty = np.zeros((0, 2))

    def draw(i: int):
        t = times[i]
        for robot, p in paths.items():
            sel = p[0] <= t
            trails[robot].set_data(p[1][sel, 0], p[1][sel, 1])
            heads[robot].set_data(*position_at(p, t).T)
        if layer is not None:
            layer.draw(t, node_positions(paths, radios, position_at, t))
            clock.set_text(f"t = {t:5.1f} s")
        else:
            draw_flights(t)
        draw_loops(t)

    def draw_flights(t: float):
        live = (fl["t0"] <= t) & (t < fl["t1"])
        frac = np.clip((t - fl["t0"]) / np.maximum(fl["t1"] - fl["t0"], 1e-9), 0, 1)[:, None]
        xy = fl["start"] + frac * (fl["end"] - fl["start"])
        flying = live & fl["delivered"]
        for kind, art in dots.items():
            sel = flying & (fl["kind"] == kind)
            art.set_offsets(xy[sel] if sel.any() else empty)
            if kind in UPLINK_KINDS:
                art.set_color([colour[r] for r in fl["robot"][sel]])
        sel_lost = live & ~fl["delivered"]
        lost.set_offsets(fl["start"][sel_lost] if sel_lost.any() else empty)
        delivered = int((fl["delivered"] & (fl["kind"] == "keyframe")
                         & (fl["t_arrive"] <= t)).sum())
        clock.set_text(f"t = {t:5.1f} s   keyframes delivered: {delivered}")

    def draw_loops(t: float):
        if loops is not None:
            now = loops[loops["t_s"] <= t]
            loop_lines.set_segments([[(a, b), (c, d)] for a, b, c, d in
                                     zip(now["xa"], now["ya"], now["xb"], now["yb"])])
            kinds = ["false" if not int(v) else k for k, v in zip(now["kind"], now["true_loop"])]
            loop_lines.set_color([LOOP_STYLES.get(k, LOOP_STYLES["intra"])[1] for k in kinds])
            loop_lines.set_linewidth([LOOP_STYLES.get(k, LOOP_STYLES["intra"])[2] for k in kinds])

    moving = [*trails.values(), loop_lines, *dots.values(), lost,
              *(layer.artists if layer is not None else []), *heads.values(), clock]
    for artist in moving:
        artist.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)

    def render(i: int):
        canvas.restore_region(background)
        draw(i)
        for artist in moving:
            ax.draw_artist(artist)
        canvas.blit(fig.bbox)
        size = canvas.get_width_height()
        return Image.frombuffer("RGBA", size, canvas.buffer_rgba()).convert("RGB")

    palette = _Palette(render(len(times) - 1), [*colour.values(), "#d62728", "black", "white",
                                                 "0.55", "0.35"]
                       + [c for _, c, _, _ in LOOP_STYLES.values()])
    frames = [palette(render(i)) for i in range(len(times))]
    plt.close(fig)
    out = Path(path)
    with atomic_path(out) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                       duration=round(1000 / fps), loop=0)
    return out


class _Palette:
    """One GIF palette for every frame (the last frame's colours plus the artists' own), and an
    exact nearest-colour mapping onto it (Pillow's own mapping is approximate, and greys the
    white background)."""

    def __init__(self, frame, colours, size: int = 96):
        from matplotlib.colors import to_rgb
        from PIL import Image

        swatch = Image.new("RGB", (len(colours) * 8, 8))
        for i, c in enumerate(colours):
            swatch.paste(tuple(round(255 * v) for v in to_rgb(c)), (i * 8, 0, i * 8 + 8, 8))
        both = Image.new("RGB", (frame.width + swatch.width, frame.height), "white")
        both.paste(frame, (0, 0))
        both.paste(swatch, (frame.width, 0))
        rgb = both.quantize(colors=size, method=Image.Quantize.MEDIANCUT).getpalette()
        self.colours = np.asarray(rgb, dtype=np.int32).reshape(-1, 3)[:size]
        brightest = int(np.argmax(self.colours.sum(axis=1)))
        self.colours[brightest] = 255  # median cut averages white with its antialiased edges
        self.flat = [int(v) for v in self.colours.reshape(-1)]
        self._lut = np.full(1 << 24, 255, dtype=np.uint8)  # packed RGB -> palette index

    def __call__(self, image):
        from PIL import Image

        a = np.asarray(image, dtype=np.uint32)
        packed = (a[..., 0] << 16) | (a[..., 1] << 8) | a[..., 2]
        index = self._lut[packed]
        new = np.unique(packed[index == 255])
        if len(new):
            rgb = np.stack([(new >> 16) & 255, (new >> 8) & 255, new & 255], axis=1).astype(np.int32)
            d = ((rgb[:, None, :] - self.colours[None, :, :]) ** 2).sum(axis=2)
            self._lut[new] = np.argmin(d, axis=1).astype(np.uint8)
            index = self._lut[packed]
        out = Image.fromarray(index, mode="P")
        out.putpalette(self.flat)
        return out
