"""``mrsim run SCENARIO.yaml [--link SPEC] [--descriptor NAME] [--keyframe-rate HZ] [--seed N]
[--out DIR] [--set key=value ...] [--report] [--rerun FILE.rrd [--rerun-images N]]``"""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser("run", help="run one scenario", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="scenario YAML file")
    p.add_argument("--link", help="uplink spec for every robot, e.g. 128kbps,50ms,1%%-loss")
    p.add_argument("--downlink", help="downlink spec for every robot")
    p.add_argument("--descriptor", help="descriptor name (see `mrsim descriptors list`)")
    p.add_argument("--keyframe-rate", type=float, metavar="HZ", help="keyframe rate in Hz")
    p.add_argument("--seed", type=int, help="random seed of the run")
    p.add_argument("--out", help="output folder (default runs/<scenario>)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scenario field by dotted path, e.g. server.min_inliers=30")
    p.add_argument("--workers", type=int, help="processes for cold feature extraction")
    p.add_argument("--report", action="store_true", help="also write report.html")
    p.add_argument("--rerun", metavar="FILE.rrd",
                   help="also write a Rerun recording of the run (needs mrsim[rerun])")
    p.add_argument("--rerun-images", type=int, default=0, metavar="N",
                   help="with --rerun: every N-th keyframe's cam0 image and features (0: none)")
    p.add_argument("--build-vocab", action="store_true",
                   help="build the descriptor's vocabulary into the cache first if it has none")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=_main)


def overrides_from_args(args) -> dict:
    from mrsim.config.scenario import parse_value
    from mrsim.errors import ConfigError

    out: dict = {}
    for item in args.set:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE")
        key, value = item.split("=", 1)
        out[key.strip()] = parse_value(value)
    for key, value in (("link", args.link), ("downlink", args.downlink),
                       ("descriptor", args.descriptor), ("keyframe_rate", args.keyframe_rate),
                       ("seed", args.seed)):
        if value is not None:
            out[key] = value
    return out


def _main(args) -> int:
    from pathlib import Path

    from mrsim.config.scenario import load_scenario
    from mrsim.outputs import summary_table
    from mrsim.runner import run_scenario

    sc = load_scenario(args.scenario, overrides_from_args(args))
    from mrsim.cli.vocab import ensure_vocabulary  # before any work: none -> one line

    ensure_vocabulary(sc.descriptor, build=args.build_vocab, quiet=args.quiet)
    from mrsim.experiments.report.rerun import check_rerun_args, write_rerun

    check_rerun_args(args.rerun, args.rerun_images)  # before the run: a bad path is one line
    out = Path(args.out) if args.out else Path("runs") / sc.name
    from mrsim.feedback import Feedback  # stage and progress lines when stderr is no terminal

    result = run_scenario(sc, out, quiet=args.quiet, workers=args.workers,
                          feedback=Feedback(quiet=args.quiet))
    if args.report:
        from mrsim.experiments.report import write_report

        write_report(out)
    if args.rerun:
        write_rerun(out, args.rerun, images_every=args.rerun_images, base_dir=sc.base_dir)
    if not args.quiet:
        print(summary_table(result.summary))
        print(f"wrote {out}/summary.json, trajectories/, messages.csv, loops.csv")
    return 0
