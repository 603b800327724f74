"""The ``torchiso`` command line: ``bench`` (Table 3), ``plan`` (Tables 6/8/10), ``compare`` (§3.3), ``bbob``,
one module per command.

Bad arguments end with one line naming the argument and its value, and exit code 2, before any
work starts.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .._version import __version__
from . import bbob, bench, compare, plan
from .common import Parser, UsageError

COMMANDS = {"bench": bench, "plan": plan, "compare": compare, "bbob": bbob}


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="torchiso", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"torchiso {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS.values():
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command].run(args)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
