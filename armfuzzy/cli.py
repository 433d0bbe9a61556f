"""The ``armfuzzy`` command line."""

from __future__ import annotations

import argparse
import sys

from .errors import ArmfuzzyError


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    reproduce(args.out, quick=args.quick, quiet=args.quiet)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="armfuzzy",
        description="Adaptive fuzzy sliding mode control of robot arms (thesis reproduction).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "reproduce",
        help="run the thesis reproduction, write figures and a summary",
        description="Run every reproduced thesis figure/table into --out.",
    )
    p.add_argument("--out", default="armfuzzy-output", help="output folder (default: %(default)s)")
    p.add_argument("--quick", action="store_true", help="shortened runs, for smoke tests")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_reproduce)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ArmfuzzyError, OSError) as exc:
        print(f"armfuzzy: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("armfuzzy: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
