"""``mrsim data``: write synthetic sequences as ASL folders, describe any dataset source, and
measure how close synthetic frames are to real ones (``realism``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "data", help="write synthetic EuRoC-format sequences, describe datasets",
        description="Write synthetic EuRoC-format sequences and describe datasets.",
    )
    sub = parser.add_subparsers(dest="data_command", metavar="ACTION", required=True)

    synth = sub.add_parser(
        "synth", help="write a synthetic sequence as an EuRoC ASL folder",
        description="Render a synthetic machine-hall sequence and write it as an EuRoC ASL folder "
                    "(mav0/cam0, cam1, depth0, imu0, state_groundtruth_estimate0).",
    )
    synth.add_argument("--sequence", required=True, metavar="NAME", help="e.g. MH_01")
    synth.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    synth.add_argument("--duration", type=float, default=None, metavar="S",
                       help="write only the first S seconds")
    synth.add_argument("--no-images", action="store_true",
                       help="write calibration, IMU, ground truth and frame lists, no PNGs")
    synth.add_argument("--no-depth", action="store_true", help="leave out depth0/")
    synth.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    synth.add_argument("--appearance", default=None, metavar="NAME",
                       help="how the hall looks: easy, euroc (default) or hard")
    synth.add_argument("--overwrite", action="store_true", help="replace an existing DIR")
    synth.set_defaults(func=_synth)

    info = sub.add_parser(
        "info", help="describe a dataset: counts, calibration, ground truth",
        description="Describe an EuRoC ASL folder, a EuRoC-style ROS1/ROS2 bag, or a synthetic "
                    "sequence (synthetic:MH_01).",
    )
    info.add_argument("source", metavar="PATH", help="ASL folder, rosbag, or synthetic:NAME")
    info.add_argument("--ground-truth", type=Path, default=None, metavar="FILE",
                      help="TUM or EuRoC CSV ground truth to use instead of the folder's own "
                           "(or the bag's topic)")
    info.add_argument("--calibration", type=Path, default=None, metavar="DIR",
                      help="rosbag: sensor.yaml folder (an ASL mav0; default: EuRoC's values)")
    info.add_argument("--topic", action="append", default=[], metavar="ROLE=TOPIC",
                      help="rosbag: topic of cam0, cam1, imu or ground_truth (default EuRoC's)")
    info.add_argument("--seed", type=int, default=0, help="seed of a synthetic source")
    info.add_argument("--appearance", default=None, metavar="NAME",
                      help="appearance of a synthetic source: easy, euroc (default) or hard")
    info.set_defaults(func=_info)
    _add_realism(sub)


def _synth(args: argparse.Namespace) -> int:
    write_synthetic(
        args.sequence, args.out, duration_s=args.duration, images=not args.no_images,
        depth=not args.no_depth, seed=args.seed, overwrite=args.overwrite,
        appearance=args.appearance,
    )
    return 0


def _info(args: argparse.Namespace) -> int:
    from mrsim.data.sources import open_source

    sequence = open_source(args.source, seed=args.seed, ground_truth=args.ground_truth,
                           appearance=args.appearance, calibration=args.calibration,
                           topics=_topics(args.topic))
    print("\n".join(info_lines(sequence)))
    return 0


def _topics(items: list[str]) -> dict[str, str]:
    from mrsim.errors import ConfigError

    out = {}
    for item in items:
        role, sep, topic = item.partition("=")
        if not sep or not role.strip() or not topic.strip():
            raise ConfigError(f"--topic {item!r}: expected ROLE=TOPIC, e.g. cam0=/cam0/image_raw")
        out[role.strip()] = topic.strip()
    return out


def write_synthetic(name: str, out_dir: Path, *, duration_s: float | None, images: bool,
                    depth: bool, seed: int, overwrite: bool,
                    appearance: str | None = None) -> None:
    import time

    from mrsim.data.asl_writer import write_asl
    from mrsim.data.sources import synthetic_sequence
    from mrsim.errors import ConfigError

    if duration_s is not None and not duration_s > 0:
        raise ConfigError(f"--duration must be > 0 seconds, got {duration_s}")
    t0 = time.perf_counter()
    if appearance is not None:
        from mrsim.data.synth import get_appearance

        get_appearance(appearance, "--appearance")
    sequence = synthetic_sequence(name, seed=seed, duration_s=duration_s, appearance=appearance)
    bar = _progress_bar(f"{name} -> {out_dir}")
    try:
        write_asl(sequence, out_dir, images=images, depth=depth, duration_s=duration_s,
                  progress=bar, overwrite=overwrite)
    finally:
        if bar is not None:
            bar.close()
    print(f"wrote {out_dir}: {name} (seed {seed}), {time.perf_counter() - t0:.1f} s")


class _TqdmProgress:
    """``progress(done, total)`` drawn as a tqdm bar on stderr."""

    def __init__(self, label: str):
        from tqdm import tqdm

        self._bar = tqdm(desc=label, unit="frame", file=sys.stderr)

    def __call__(self, done: int, total: int) -> None:
        self._bar.total = total
        self._bar.update(done - self._bar.n)

    def close(self) -> None:
        self._bar.close()


def _progress_bar(label: str) -> _TqdmProgress | None:
    return _TqdmProgress(label) if sys.stderr.isatty() else None


def info_lines(sequence) -> list[str]:
    """Human-readable description of a :class:`Sequence` (counts, calibration, ground truth)."""
    import numpy as np

    t = sequence.frame_t_ns
    lines = [
        f"sequence      {sequence.name}  ({sequence.source}: {sequence.origin})",
        f"duration      {sequence.duration_s:.3f} s  ({int(t[0])} .. {int(t[-1])} ns)",
        f"frames        cam0 {len(t)}" + _cam1_count(sequence),
    ]
    if not getattr(sequence, "images_present", True):
        lines[-1] += "  (timestamps only: no PNGs were written)"
    dropped = getattr(sequence, "dropped_rows", {})
    if dropped:
        lines.append("dropped rows  " + ", ".join(f"{k} {v}" for k, v in dropped.items())
                     + f"  ({getattr(sequence, 'dropped_reason', 'data.csv rows without a PNG')})")
    for label, cam in (("cam0", sequence.cam0), ("cam1", sequence.cam1)):
        if cam is not None:
            lines.append(f"{label}          {_camera_text(cam)}")
    if sequence.cam1 is not None:
        baseline_m = float(np.linalg.norm(sequence.T_C0_C1[:3, 3]))
        lines.append(f"stereo        baseline {baseline_m:.4f} m")
    imu = sequence.imu
    if imu is None:
        lines.append("imu           none")
    else:
        lines.append(
            f"imu           {len(imu)} samples at {imu.rate_hz:g} Hz; gyro noise "
            f"{imu.gyro_noise_density:g} rad/s/sqrt(Hz), random walk {imu.gyro_random_walk:g}; "
            f"accel noise {imu.accel_noise_density:g} m/s^2/sqrt(Hz), random walk "
            f"{imu.accel_random_walk:g}"
        )
    lines.append(f"depth         {'yes' if sequence.has_depth else 'no'}")
    lines.append("ground truth  " + _ground_truth_text(sequence))
    describe = getattr(sequence, "describe", None)  # e.g. a rosbag: topics and calibration
    if describe is not None:
        lines += describe()
    return lines


def _cam1_count(sequence) -> str:
    if sequence.cam1 is None:
        return ", no cam1"
    stereo = getattr(sequence, "stereo_frames", None)
    paired = len(stereo()) if stereo else len(sequence.frame_t_ns)
    return f", stereo pairs {paired}"


def _camera_text(cam) -> str:
    dist = ", ".join(f"{d:.6g}" for d in cam.distortion)
    return (f"{cam.width_px}x{cam.height_px} at {cam.rate_hz:g} Hz, fu {cam.fu:g} fv {cam.fv:g} "
            f"cu {cam.cu:g} cv {cam.cv:g}, {cam.distortion_model} [{dist}]")


def _ground_truth_text(sequence) -> str:
    if not getattr(sequence, "has_ground_truth", True):
        return "none (give one with --ground-truth FILE)"
    gt = sequence.ground_truth
    offset_s = (gt.t_start_ns - int(sequence.frame_t_ns[0])) * 1e-9
    covered = len(sequence.frames_with_ground_truth())
    where = getattr(sequence, "ground_truth_origin", None) or getattr(
        sequence, "ground_truth_path", None)
    return (
        f"{len(gt)} poses, {gt.duration_s:.3f} s, path length {gt.path_length_m:.2f} m, "
        f"starts {offset_s:+.3f} s after the first frame; {covered}/{len(sequence.frame_t_ns)} "
        f"frames covered" + (f"  ({where})" if where else "")
    )


def _add_realism(sub) -> None:
    realism = sub.add_parser(
        "realism", help="image statistics of synthetic against real frames",
        description="Measure image statistics (sharpness, corners, flat areas, static and moving "
                    "matches, noise, intensity) of synthetic sequences against real EuRoC ASL "
                    "folders; print them side by side with ratios.",
    )
    realism.add_argument("--sequence", nargs="+", default=None, metavar="NAME",
                         help="synthetic sequences (default: MH_01 MH_02 MH_03)")
    realism.add_argument("--real", nargs="+", type=Path, default=None, metavar="ASL_FOLDER",
                         help="real EuRoC ASL folders (default: ../shared/data/euroc_v101_micro "
                              "beside the repository, when it exists)")
    realism.add_argument("--ground-truth", nargs="+", type=Path, default=(), metavar="FILE",
                         help="TUM or EuRoC CSV ground truth of each --real folder, in order "
                              "(without one, still/moving is decided from the images)")
    realism.add_argument("--no-real", action="store_true", help="synthetic column only")
    realism.add_argument("--appearance", default=None, metavar="NAME",
                         help="appearance of the synthetic world (default: the world's default, "
                              "euroc)")
    realism.add_argument("--frames", type=int, default=40, metavar="N",
                         help="frames spread over each sequence for per-frame statistics (40)")
    realism.add_argument("--static-pairs", type=int, default=24, metavar="N",
                         help="static pairs per sequence, at most (24)")
    realism.add_argument("--moving-windows", type=int, default=12, metavar="N",
                         help="moving windows of 11 frames per sequence, at most (12)")
    realism.add_argument("--duration", type=float, default=None, metavar="S",
                         help="use only the first S seconds of each synthetic sequence")
    realism.add_argument("--seed", type=int, default=0, help="synthetic noise seed (default 0)")
    realism.add_argument("--out", type=Path, default=None, metavar="DIR",
                         help="write realism.json, realism.csv and realism.png here")
    realism.set_defaults(func=_realism)


def _realism(args: argparse.Namespace) -> int:
    from mrsim.data.realism.report import (
        DEFAULT_SEQUENCES, build_report, default_real_folders, table_text, write_report,
    )
    from mrsim.errors import ConfigError

    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration must be > 0 seconds, got {args.duration}")
    for name in ("static_pairs", "moving_windows"):
        if getattr(args, name) < 0:
            raise ConfigError(f"--{name.replace('_', '-')} must be >= 0, got {getattr(args, name)}")
    if args.no_real and args.real:
        raise ConfigError("--no-real and --real exclude each other")
    real = () if args.no_real else (args.real or default_real_folders())
    report = build_report(
        tuple(args.sequence or DEFAULT_SEQUENCES), tuple(real),
        ground_truths=tuple(args.ground_truth), appearance=args.appearance, frames=args.frames,
        seed=args.seed, duration_s=args.duration, static_windows=args.static_pairs,
        moving_windows=args.moving_windows,
    )
    print(table_text(report))
    if args.out is not None:
        for path in write_report(report, args.out):
            print(f"wrote {path}")
    return 0
