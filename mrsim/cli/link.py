"""``mrsim link``: the link models on their own.

  mrsim link replay --link SPEC [--seed N] trace.csv   replay t_send_s,size_bytes rows; print
                                                       them with t_delivered_s (empty: lost)
  mrsim link presets [--sources]                       list the named presets
  mrsim link parse SPEC                                show how a spec string is understood
"""

from __future__ import annotations

import argparse
import sys


def add_parser(sub) -> None:
    p = sub.add_parser("link", help="replay traces through a link model, list presets",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    cmds = p.add_subparsers(dest="link_command", metavar="SUBCOMMAND")

    r = cmds.add_parser("replay", help="replay a CSV of sends through one link")
    r.add_argument("--link", required=True, metavar="SPEC",
                   help="link spec, e.g. 128kbps,50ms,10ms-jitter,1%%-loss or a preset")
    r.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    r.add_argument("trace", metavar="trace.csv", help="CSV with columns t_send_s,size_bytes "
                   "('-' reads standard input)")
    r.set_defaults(func=_replay)

    pr = cmds.add_parser("presets", help="list the named link presets")
    pr.add_argument("--sources", action="store_true", help="also print where the numbers come from")
    pr.set_defaults(func=_presets)

    pa = cmds.add_parser("parse", help="print a parsed link spec")
    pa.add_argument("spec", metavar="SPEC")
    pa.set_defaults(func=_parse)

    p.set_defaults(func=lambda _args: (p.print_help(), 0)[1])


def replay_file(spec_text: str, seed: int, path: str) -> str:
    """The replayed CSV text for the sends in ``path`` (``'-'``: standard input)."""
    from netmodels import parse_link, simulate_trace
    from netmodels.replay import parse_sends_csv, read_sends_csv, replay_csv_text

    spec = parse_link(spec_text)
    if path == "-":
        header, rows, sends = parse_sends_csv(sys.stdin.read(), "<stdin>")
    else:
        header, rows, sends = read_sends_csv(path)
    from netmodels.plugins import PluginLinkSpec, simulate_plugin_trace  # issue 17

    replay = simulate_plugin_trace if isinstance(spec, PluginLinkSpec) else simulate_trace
    return replay_csv_text(header, rows, replay(spec, sends, seed=seed))


def _replay(args) -> int:
    sys.stdout.write(replay_file(args.link, args.seed, args.trace))
    return 0


def _presets(args) -> int:
    from netmodels import presets

    width = max(len(n) for n in presets)
    for name in presets:
        info = presets.info(name)
        aliases = presets.aliases_of(name)
        alias_text = f" (alias: {', '.join(aliases)})" if aliases else ""
        print(f"{name:<{width}}  {info.spec_text}")
        print(f"{'':<{width}}  {info.description}{alias_text}")
        if args.sources:
            print(f"{'':<{width}}  source: {info.source}")
    return 0


def _parse(args) -> int:
    import json

    from netmodels import parse_link

    spec = parse_link(args.spec)
    print(spec)
    print(json.dumps(spec.to_dict(), indent=2))
    return 0
