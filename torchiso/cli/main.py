"""The ``torchiso`` command line: ``bench`` (Table 3), ``plan`` (Tables 6/8/10), ``compare`` (§3.3),
one module per command.

Bad arguments end with one line naming the argument and its value, and exit code 2, before any
work starts.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Sequence

from .._version import __version__
from ..workflows import distributed
from . import bench, compare, plan
from .common import Parser, UsageError, quiet_rank

COMMANDS = {"bench": bench, "plan": plan, "compare": compare}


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
        if not hasattr(args, "dist_timeout"):
            return COMMANDS[args.command].run(args)
        return _run_sharded(args)
    except distributed.DistributedError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def _run_sharded(args: argparse.Namespace) -> int:
    """Run a command that shards its evaluation when torchrun started several ranks
    (:mod:`torchiso.workflows.distributed`); rank 0 alone prints results and writes files."""
    with distributed.session(args.device, args.dist_timeout) as args.device:
        if distributed.is_main():
            return COMMANDS[args.command].run(args)
        quiet_rank(args)
        with open(os.devnull, "w") as null, contextlib.redirect_stdout(null):
            return COMMANDS[args.command].run(args)


if __name__ == "__main__":
    sys.exit(main())
