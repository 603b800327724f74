"""``torchiso recover``: the whole ``.rrd`` recording of a run that ``kill -9`` (or a power cut)
cut short, from the ``.partial`` file it left (:mod:`torchiso.monitors.rerun.recover`).

Exit codes: 0 written and verified; 2 bad input (one line naming the file, nothing written);
1 the rewritten file failed its checks (nothing moved into place, the ``.partial`` kept).
"""

from __future__ import annotations

import argparse
import os
import sys

from ..monitors.rerun.recover import RecoveryError, recover
from .common import UsageError


def add_parser(sub) -> None:
    r = sub.add_parser("recover", help="make the .rrd.partial of a killed run a whole recording")
    r.add_argument("partial", metavar="FILE", help="the .rrd.partial a killed run left")
    r.add_argument("-o", "--out", default=None,
                   help="the recording to write, which must not exist (default: FILE without "
                        ".partial)")
    r.add_argument("--keep-partial", action="store_true",
                   help="keep FILE (default: removed once the recording is written and verified)")


def run(args: argparse.Namespace) -> int:
    if "rerun" not in sys.modules:
        # Rerun's reader reports the ignored incomplete last message as a coloured log line on
        # stderr; that tail is expected after a kill, and the summary below says what was kept
        os.environ.setdefault("RUST_LOG", "error")
    try:
        done = recover(args.partial, args.out, keep_partial=args.keep_partial)
    except ImportError as exc:
        raise UsageError(f"torchiso recover: needs rerun-sdk, a dependency of torchiso "
                         f"(pip install rerun-sdk): {exc}") from None
    except (ValueError, OSError) as exc:
        raise UsageError(f"torchiso recover: {exc}") from None
    except RecoveryError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    g = done.generations
    span = f"generations {g[0]} to {g[-1]} ({len(g)} logged)" if len(g) else "no generation"
    kept = f"removed {args.partial}" if done.partial_removed else f"kept {args.partial}"
    print(f"wrote {done.path}: {span}, {done.rows} rows, accepted by rerun rrd verify; {kept} "
          f"(open with: rerun {done.path})")
    return 0
