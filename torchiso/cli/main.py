"""The ``torchiso`` command line: ``plan`` (Tables 6/8/10), ``fly`` (a plan in the flight simulation),
``mission`` (fly, meet events, re-plan: a closed loop), ``compare`` (§3.3), ``bench`` (Table 3),
``bbob``, ``recover`` (a recording cut by a hard kill).

One module per command. Bad arguments end with one line naming the argument and its value, and
exit code 2, before any work starts. Under torchrun, ``plan`` and ``compare`` shard their
evaluation (rank 0 alone prints and writes files); ``bench`` and ``bbob`` do not shard, and
refuse to run as one of several ranks (exit 2) rather than run whole on each.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Sequence

from .._version import __version__
from ..workflows import distributed
from . import bbob, bench, compare, fly, mission, plan, recover
from .common import Parser, UsageError, quiet_rank
from .signals import Abort

COMMANDS = {"bench": bench, "plan": plan, "fly": fly, "mission": mission, "compare": compare, "bbob": bbob,
            "recover": recover}


def build_parser(*, defaults: bool = True) -> argparse.ArgumentParser:
    """The parser; ``defaults=False`` leaves out every option not written on the command line
    (what :func:`given_options` reads)."""
    parser = Parser(prog="torchiso", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"torchiso {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS.values():
        command.add_parser(sub)
    if not defaults:
        for p in sub.choices.values():
            for action in p._actions:  # set_defaults() would store SUPPRESS as a value
                action.default = argparse.SUPPRESS
    return parser


def given_options(argv: Sequence[str] | None) -> frozenset[str]:
    """The options written on the command line (their ``dest``), defaults left out: what
    ``--resume`` checks against the checkpoint's settings."""
    return frozenset(vars(build_parser(defaults=False).parse_args(argv))) - {"command"}


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        args.given = given_options(argv)
        if not hasattr(args, "dist_timeout"):  # the commands that shard take --dist-timeout
            _refuse_torchrun(args.command)
            return COMMANDS[args.command].run(args)
        return _run_sharded(args)
    except distributed.DistributedError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Abort as exc:  # a second signal: stopped at once, every file written is whole
        print(f"stopped at once by a second {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (``torchiso plan ... | head``): files are written already; stop
        # quietly, and keep Python from complaining again when it flushes stdout at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


def _refuse_torchrun(command: str) -> None:
    """A command that does not shard, started as one of several ranks, would run whole on every
    rank, each printing and writing the same files: refuse before any work."""
    if distributed.launched():
        raise UsageError(f"torchiso {command}: not sharded across processes (WORLD_SIZE="
                         f"{os.environ['WORLD_SIZE']}); run it as one process, without torchrun")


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
