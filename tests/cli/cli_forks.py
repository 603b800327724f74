"""Run many ``python -m torchiso`` command lines for the price of one interpreter start.

The script imports torchiso's command line once, then runs each command line of the JSON list on
stdin in a child forked from it, as ``python -m torchiso`` runs it (``torchiso.__main__``), with its
own working directory, its own stdout and stderr, and a folder of stand-in modules put first on
its import path. It prints one JSON object: its own import's stderr (which the command line would
print on every start), and each child's exit code, stdout and stderr.

Forking before any torch operation leaves no OpenMP thread pool behind to hang a child. Where
there is no ``fork`` (Windows), each command line starts its own interpreter instead.
"""

from __future__ import annotations

import contextlib
import json
import os
import runpy
import subprocess
import sys
import tempfile


def run_child(argv: list[str], cwd: str, path_first: str | None) -> int:
    os.chdir(cwd)
    if path_first is not None:
        sys.path.insert(0, path_first)
    sys.argv = ["torchiso", *argv]
    try:
        runpy.run_module("torchiso", run_name="__main__", alter_sys=True)
        return 0
    except SystemExit as exc:
        if exc.code is None or isinstance(exc.code, int):
            return exc.code or 0
        print(exc.code, file=sys.stderr)
        return 1


def start_one(argv: list[str], cwd: str, path_first: str | None) -> dict:
    """The command line in an interpreter of its own: where ``fork`` is missing."""
    path = [p for p in (path_first, *sys.path) if p]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path)}
    proc = subprocess.run([sys.executable, "-m", "torchiso", *argv], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=300)
    return {"returncode": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr}


def fork_one(argv: list[str], cwd: str, path_first: str | None) -> dict:
    if not hasattr(os, "fork"):
        return start_one(argv, cwd, path_first)
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child: never return into the parent's code
            code = 1
            try:
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)
                code = run_child(argv, cwd, path_first)
            except BaseException:  # noqa: BLE001  (reported on the child's stderr)
                import traceback

                traceback.print_exc()
            finally:
                with contextlib.suppress(Exception):
                    sys.stdout.flush()
                    sys.stderr.flush()
                os._exit(code)
        _, status = os.waitpid(pid, 0)
        out.seek(0)
        err.seek(0)
        return {"returncode": os.waitstatus_to_exitcode(status),
                "stdout": out.read().decode(errors="replace"), "stderr": err.read().decode(errors="replace")}


def main() -> None:
    cases = json.load(sys.stdin)
    with tempfile.TemporaryFile() as startup:  # fd 2 itself: C++ warnings bypass sys.stderr
        saved = os.dup(2)
        os.dup2(startup.fileno(), 2)
        try:
            import torchiso.cli.main  # noqa: F401  (what every child starts with)
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
        startup.seek(0)
        startup_stderr = startup.read().decode(errors="replace")
    already = sorted({c["missing"] for c in cases if c["missing"]} & set(sys.modules))
    results = {c["name"]: fork_one(c["argv"], c["cwd"], c["path_first"]) for c in cases}
    json.dump({"startup_stderr": startup_stderr, "imported_before_fork": already,
               "results": results}, sys.stdout)


if __name__ == "__main__":
    main()
