"""``mrsim report RUN_DIR``: a self-contained teaching page of one run (RUN_DIR/report.html)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "report", help="write a self-contained HTML report of one run",
        description="Write RUN_DIR/report.html: trajectories with loops, link timelines, "
                    "keyframe latency, the summary tables and an animation of the run.",
    )
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a folder written by mrsim run")
    parser.add_argument("--out", type=Path, default=None, metavar="FILE",
                        help="where to write the page (default: RUN_DIR/report.html)")
    parser.add_argument("--no-animation", action="store_true", help="leave the GIF out (faster)")
    parser.add_argument("--frames", type=int, default=120, metavar="N",
                        help="animation frames (default 120, at 10 frames/s)")
    parser.add_argument("--rerun", type=Path, default=None, metavar="FILE.rrd",
                        help="also write a Rerun recording of the run (needs mrsim[rerun])")
    parser.add_argument("--rerun-images", type=int, default=0, metavar="N",
                        help="with --rerun: every N-th keyframe's cam0 image and features, read "
                             "from the robots' sources (relative ones from here; 0: none)")
    parser.set_defaults(func=_report)


def _report(args: argparse.Namespace) -> int:
    from mrsim.errors import ConfigError
    from mrsim.experiments.report import write_report
    from mrsim.experiments.report.rerun import check_rerun_args, write_rerun

    if args.frames < 2:
        raise ConfigError(f"--frames: {args.frames} must be at least 2")
    check_rerun_args(args.rerun, args.rerun_images)
    path = write_report(args.run_dir, args.out, animation=not args.no_animation,
                        max_frames=args.frames)
    print(path)
    if args.rerun:
        print(write_rerun(args.run_dir, args.rerun, images_every=args.rerun_images))
    return 0
