"""The ``mrsim`` command line.

Each sub-command lives in its own module (``mrsim/cli/<name>.py``) that exposes
``add_parser(subparsers)``; the parser sets ``func`` to a callable taking the parsed
namespace. The namespace never travels past the CLI module: each command converts it to
typed values and calls a typed function. Heavy imports happen inside the command functions.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# sub-command modules, in the order --help lists them
_COMMANDS = ("run", "sweep", "plot", "report", "data", "link", "descriptors", "vocab")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mrsim",
        description="Multi-robot visual SLAM simulator with emulated communication links.",
    )
    from mrsim import __version__

    parser.add_argument("--version", action="version", version=f"mrsim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:  # every command ships: one that fails to import is a bug, not hidden
        importlib.import_module(f"mrsim.cli.{name}").add_parser(sub)
    return parser


def _user_error_types() -> tuple[type[BaseException], ...]:
    """The roots of user errors of the three packages (each printed as one line)."""
    from descriptors.errors import DescriptorError
    from mrsim.errors import MrsimError
    from netmodels.errors import NetmodelsError

    return MrsimError, NetmodelsError, DescriptorError


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    user_errors = _user_error_types()
    try:
        rc = args.func(args)
    except user_errors as exc:
        print(f"mrsim: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("mrsim: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
