"""A run as a Rerun recording (``.rrd``), on the simulation clock, built from the run folder.

``mrsim run ... --rerun FILE.rrd`` and ``mrsim report RUN_DIR --rerun FILE.rrd`` both call
:func:`write_rerun`, which reads only the run's files (``summary.json``, ``scenario.json``,
``trajectories/``, ``keyframes.csv``, ``loops.csv``, ``messages.csv``, ``link_timeline.csv``).
Everything is logged on one timeline, ``sim_time`` (seconds since the scenario start):

- ``world/robots/<robot>/{gt,odom,online,final}``: positions at every replayed frame (the
  estimates aligned for display as in the report: odometry per robot, online and final under one
  joint alignment); ``world/robots/<robot>/keyframes``: each keyframe's true position when it
  was made (grey: never delivered);
- ``world/loops/{accepted,false,rejected}``: a segment between the two keyframes' true positions
  when the server decided (false: accepted at the wrong place); ``stats/loops/*`` their running
  counts; ``log/loops`` one line each;
- ``network/in_flight/<kind>``: messages sent and not yet delivered, per kind;
  ``network/lost/<kind>``: running count of messages never delivered;
- ``links/<robot>/<up|down>/backlog_bytes``, ``offered_kbps`` and ``delivered_kbps`` (1 s bins);
- optionally (``images_every=N``) every N-th keyframe's cam0 image (JPEG) with its extracted
  features (``images/<robot>/cam0`` and ``.../features``: window features green, extra corners
  orange), read again from the robot's source and the feature cache.

The 3D view of the bundled blueprint shows everything from the start up to the time cursor, so
trajectories grow as trails while one scrubs. The file is written under a temporary name in its
folder and renamed at the end.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mrsim.errors import ConfigError

RERUN_REQUIREMENT = "rerun-sdk>=0.46,<0.47"
INSTALL_HINT = "pip install 'mrsim[rerun]'"
TIMELINE = "sim_time"
RATE_BIN_S = 1.0
TRAJECTORY_RADII = {"gt": 0.03, "odom": 0.02, "online": 0.025, "final": 0.025}
TRAJECTORY_SHADE = {"gt": 1.0, "odom": 0.45, "online": 0.7, "final": 0.85}  # of the robot colour
LOOP_COLOURS = {"accepted": (44, 160, 44), "false": (214, 39, 40), "rejected": (150, 150, 150)}
FEATURE_COLOURS = {"window": (40, 220, 40), "extra": (255, 150, 30)}
JPEG_QUALITY = 85


def require_rerun(flag: str = "--rerun"):
    """The ``rerun`` module, or one line saying how to install it."""
    try:
        import rerun
    except ImportError:
        raise ConfigError(f"{flag} needs the rerun-sdk package (about 530 MB installed), which "
                          f"is not installed: {INSTALL_HINT} (or pip install "
                          f"'{RERUN_REQUIREMENT}')") from None
    return rerun


def check_rrd_path(path: str | os.PathLike, flag: str = "--rerun") -> Path:
    """``path`` as a place for a new recording: its folder is created when missing; a path
    that is a folder, or whose folder cannot be made, is refused in one line."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{flag} {path}: is a folder; give a file name such as "
                          f"{path / 'run.rrd'}")
    if path.suffix != ".rrd":
        raise ConfigError(f"{flag} {path}: a Rerun recording's name ends in .rrd")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{flag} {path}: cannot create its folder {path.parent}: "
                          f"{exc.strerror or exc}") from None
    if not os.access(path.parent, os.W_OK):
        raise ConfigError(f"{flag} {path}: its folder {path.parent} is not writable")
    return path


def check_rerun_args(path: str | os.PathLike | None, images_every: int = 0) -> None:
    """What the CLI checks before any work: rerun installed, the path usable, images >= 0."""
    if path is None:
        if images_every:
            raise ConfigError("--rerun-images needs --rerun FILE.rrd")
        return
    if images_every < 0:
        raise ConfigError(f"--rerun-images: {images_every} must be >= 0")
    require_rerun()
    check_rrd_path(path)


def write_rerun(run_dir: str | os.PathLike, path: str | os.PathLike, *, images_every: int = 0,
                base_dir: str | os.PathLike | None = None) -> Path:
    """Write the recording of the finished run in ``run_dir`` to ``path`` (see the module
    docstring); ``base_dir`` resolves relative robot sources for images (default: the current
    folder). Returns ``path``."""
    check_rerun_args(path, images_every)
    rr = require_rerun()
    from mrsim.experiments.report.data import load_run

    path = Path(path)
    data = load_run(run_dir)
    summary = data.summary
    tmp = path.parent / f".{path.name}.partial-{os.getpid()}.rrd"
    rec_id = f"{summary.scenario}-{summary.config_hash}-seed{summary.seed}"
    rec = rr.RecordingStream("mrsim", recording_id=rec_id, send_properties=False)
    rec.set_log_time_enabled(False)  # one clock only: the simulation's
    rec.set_log_tick_enabled(False)
    try:
        rec.save(tmp, default_blueprint=_blueprint(data, images_every > 0))
        _Recorder(rr, rec, data).log_all(summary, images_every, base_dir)
        rec.flush()
        rec.disconnect()
        os.replace(tmp, path)
    except BaseException:
        rec.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    return path


def _blueprint(data, with_images: bool):
    import rerun.blueprint as rrb

    everything_so_far = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                             end=rrb.TimeRangeBoundary.cursor_relative())
    plots = [rrb.TimeSeriesView(origin="network", name="messages in flight"),
             rrb.TimeSeriesView(origin="links", name="links: backlog and rate"),
             rrb.TimeSeriesView(origin="stats", name="loops")]
    right = [*plots, rrb.TextLogView(origin="log", name="loops log")]
    left = [rrb.Spatial3DView(origin="world", name="world (top: everything so far)",
                              time_ranges=[everything_so_far])]
    if with_images:
        left.append(rrb.Horizontal(*[rrb.Spatial2DView(origin=f"images/{r}", name=f"{r} cam0")
                                     for r in data.robots]))
        left = [rrb.Vertical(*left, row_shares=[3, 1])]
    return rrb.Blueprint(rrb.Horizontal(*left, rrb.Vertical(*right), column_shares=[3, 2]),
                         collapse_panels=False)


class _Recorder:
    """Logs one run's tables into a recording stream (column-wise where it can)."""

    def __init__(self, rr, rec, data):
        from mrsim.experiments.report.figures import robot_colours

        self.rr, self.rec, self.data = rr, rec, data
        self.colours = {r: tuple(int(round(255 * v)) for v in c[:3])
                        for r, c in robot_colours(data.robots).items()}
        self.start_s = _start_offsets(data)

    def _columns(self, entity: str, t_s, columns) -> None:
        times = self.rr.TimeColumn(TIMELINE, duration=np.asarray(t_s, dtype=np.float64))
        self.rec.send_columns(entity, indexes=[times], columns=columns)

    def _scalars(self, entity: str, t_s, values) -> None:
        if len(t_s):
            self._columns(entity, t_s, self.rr.Scalars.columns(scalars=np.asarray(
                values, dtype=np.float64)))

    def log_all(self, summary, images_every: int, base_dir) -> None:
        from mrsim.outputs import summary_table

        self.rec.log("world", self.rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.rec.log("summary", self.rr.TextDocument(summary_table(summary)), static=True)
        self.trajectories()
        self.keyframes()
        self.loops()
        self.messages()
        self.links()
        if images_every:
            self.images(images_every, base_dir)

    def trajectories(self) -> None:
        for robot, kinds in self.data.trajectories.items():
            colour = np.array(self.colours[robot], dtype=float)
            for kind, (t_rel_s, xyz) in kinds.items():
                shade = tuple(int(v) for v in colour * TRAJECTORY_SHADE[kind])
                self._columns(f"world/robots/{robot}/{kind}", self.start_s[robot] + t_rel_s,
                              self.rr.Points3D.columns(positions=xyz))
                self.rec.log(f"world/robots/{robot}/{kind}", self.rr.Points3D.from_fields(
                    colors=[shade], radii=[TRAJECTORY_RADII[kind]]), static=True)

    def keyframes(self) -> None:
        kf = self.data.keyframes
        if kf is None:
            return
        for robot, g in kf.groupby("robot", sort=True):
            g = g.sort_values("t_s")
            xyz = g[["gt_x", "gt_y", "gt_z"]].to_numpy(dtype=float)
            delivered = g["delivered"].to_numpy(dtype=int) == 1
            colours = np.where(delivered[:, None], np.array(self.colours[str(robot)]),
                               np.array([128, 128, 128])).astype(np.uint8)
            self._columns(f"world/robots/{robot}/keyframes", g["t_s"].to_numpy(dtype=float),
                          self.rr.Points3D.columns(positions=xyz, colors=colours,
                                                   radii=np.full(len(g), 0.06)))

    def loops(self) -> None:
        from mrsim.experiments.report.data import keyframe_positions

        loops = self.data.loops
        if loops is None or not len(loops):
            return
        loops = loops.sort_values("t_s", kind="stable")
        pos = keyframe_positions(self.data)
        accepted = loops["accepted"].to_numpy(dtype=int) == 1
        true_loop = loops["true_loop"].to_numpy(dtype=int) == 1
        outcome = np.where(~accepted, "rejected", np.where(true_loop, "accepted", "false"))
        t_s = loops["t_s"].to_numpy(dtype=float)
        for name in LOOP_COLOURS:
            sel = outcome == name
            self._scalars(f"stats/loops/{name}", t_s[sel], np.arange(1, sel.sum() + 1))
            rows = [(t, pos.get((str(a), int(ka))), pos.get((str(b), int(kb))))
                    for t, a, ka, b, kb in zip(t_s[sel], loops["robot_a"][sel],
                                               loops["kf_a"][sel], loops["robot_b"][sel],
                                               loops["kf_b"][sel])]
            rows = [(t, pa, pb) for t, pa, pb in rows if pa is not None and pb is not None]
            if rows:
                strips = np.array([[pa, pb] for _, pa, pb in rows], dtype=float)
                self._columns(f"world/loops/{name}", [t for t, _, _ in rows],
                              self.rr.LineStrips3D.columns(strips=strips))
                self.rec.log(f"world/loops/{name}", self.rr.LineStrips3D.from_fields(
                    colors=[LOOP_COLOURS[name]], radii=[0.02]), static=True)
        text = [f"{a} kf {ka} - {b} kf {kb}: {o} ({k}, {n} inliers"
                + (f", {r})" if isinstance(r, str) and r else ")")
                for a, ka, b, kb, o, k, n, r in zip(
                    loops["robot_a"], loops["kf_a"], loops["robot_b"], loops["kf_b"], outcome,
                    loops["kind"], loops["inliers"], loops["reason"])]
        levels = ["INFO" if o == "accepted" else "WARN" if o == "false" else "DEBUG"
                  for o in outcome]
        self._columns("log/loops", t_s, self.rr.TextLog.columns(text=text, level=levels))

    def messages(self) -> None:
        m = self.data.messages
        if m is None or not len(m):
            return
        m = m[m["t_sent_s"].notna()]
        for kind, g in m.groupby("kind", sort=True):
            sent = g["t_sent_s"].to_numpy(dtype=float)
            got = g["t_delivered_s"].to_numpy(dtype=float)
            arrived = np.isfinite(got)
            t_s, count = in_flight(sent[arrived], got[arrived])
            self._scalars(f"network/in_flight/{kind}", t_s, count)
            lost = np.sort(sent[~arrived])
            self._scalars(f"network/lost/{kind}", lost, np.arange(1, len(lost) + 1))

    def links(self) -> None:
        from mrsim.experiments.report.data import binned_rates

        timeline = self.data.link_timeline
        if timeline is None or not len(timeline):
            return
        for (robot, direction), g in timeline.groupby(["robot", "direction"], sort=True):
            g = g.sort_values("t_s", kind="stable")
            self._scalars(f"links/{robot}/{direction}/backlog_bytes",
                          g["t_s"].to_numpy(dtype=float), g["queue_bytes"].to_numpy(dtype=float))
        rates = binned_rates(timeline, RATE_BIN_S)
        if rates is None:
            return
        for (robot, direction), g in rates.groupby(["robot", "direction"], sort=True):
            for col in ("offered_kbps", "delivered_kbps"):
                self._scalars(f"links/{robot}/{direction}/{col}", g["t_s"].to_numpy(dtype=float),
                              g[col].to_numpy(dtype=float))

    def images(self, every: int, base_dir) -> None:
        import cv2

        kf = self.data.keyframes
        if kf is None:
            return
        stores = _feature_stores(self.data, base_dir)
        for robot, g in kf.groupby("robot", sort=True):
            store = stores[str(robot)]
            for t_s, index in list(zip(g["t_s"], g["frame_index"]))[::every]:
                grey = store.sequence.image(int(index), 0)
                ok, jpeg = cv2.imencode(".jpg", grey, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
                if not ok:  # pragma: no cover - OpenCV failure
                    raise RuntimeError(f"cannot encode the keyframe image of {robot} as JPEG")
                f = store.get(int(index))
                win = np.arange(len(f.keypoints_xy)) < f.n_window
                colours = np.where(win[:, None], np.array(FEATURE_COLOURS["window"]),
                                   np.array(FEATURE_COLOURS["extra"])).astype(np.uint8)
                self.rec.set_time(TIMELINE, duration=float(t_s))
                self.rec.log(f"images/{robot}/cam0", self.rr.EncodedImage(
                    contents=jpeg.tobytes(), media_type="image/jpeg"))
                self.rec.log(f"images/{robot}/cam0/features", self.rr.Points2D(
                    f.keypoints_xy, colors=colours, radii=2.0))


def in_flight(sent_s: np.ndarray, delivered_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Messages on their way (sent, not yet delivered) after each send and delivery: times and
    counts. A message delivered the instant it is sent is never counted."""
    t = np.concatenate([sent_s, delivered_s])
    step = np.concatenate([np.ones(len(sent_s)), -np.ones(len(delivered_s))])
    order = np.lexsort((step, t))  # at one instant, deliveries before sends
    t, count = t[order], np.cumsum(step[order])
    if not len(t):
        return t, count
    last = np.r_[t[1:] != t[:-1], True]  # one value per instant: the count after it
    return t[last], count[last]


def _start_offsets(data) -> dict[str, float]:
    """robot -> simulation time of its first replayed frame (``start_offset_s``)."""
    import json

    path = data.run_dir / "scenario.json"
    robots = json.loads(path.read_text()).get("robots", []) if path.is_file() else []
    given = {r.get("name"): float(r.get("start_offset_s") or 0.0) for r in robots}
    return {name: given.get(name, 0.0) for name in data.robots}


def _feature_stores(data, base_dir) -> dict:
    """robot -> FeatureStore over its source, as in the run (for keyframe images)."""
    import json

    from mrsim.config.scenario import scenario_from_dict
    from mrsim.data.sources import open_robot_source
    from mrsim.robot.features import FeatureStore

    path = data.run_dir / "scenario.json"
    if not path.is_file():
        raise ConfigError(f"--rerun-images: {data.run_dir} has no scenario.json (which says "
                          "where the robots' images come from)")
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    sc = scenario_from_dict(json.loads(path.read_text()), base_dir=base, origin=str(path))
    stores = {}
    for r in sc.robots:
        seq = open_robot_source(r, base_dir=base, seed=sc.data_seed,
                                appearance=sc.world.appearance)
        stores[r.name] = FeatureStore(seq, sc.descriptor, sc.features)
    return stores
