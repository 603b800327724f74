"""Bad input through the real command line (``python -m torchiso``): exit code 2 before any work,
and one line on stderr that names the flag or the file, with no traceback, no warning of a library
(its site-packages path), no terminal escape code, and nothing on stdout.

Each command runs in a child forked from one interpreter that has imported the command line
(``cli_forks.py``), as ``python -m torchiso`` runs it, so the whole table costs one interpreter
start; what that import prints, which every start would print, must be nothing."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import pytest
import torch

from torchiso.cli import main
from torchiso.cli.main import build_parser

ROOT = Path(__file__).resolve().parents[2]


class Case(NamedTuple):
    argv: tuple[str, ...]  # "{d}" stands for the folder of the files below
    needle: str  # what the line must say (the flag or file, and the reason)
    missing: str | None = None  # a module made to fail on import, as if not installed


def case(cmdline: str, needle: str, missing: str | None = None) -> Case:
    return Case(tuple(cmdline.split()), needle, missing)


CASES = {
    # checkpoints: malicious pickles are refused without running them, damaged files say so
    "evil-torch-save": case("plan --resume {d}/evil.pt",
                            "--resume '{d}/evil.pt': not a torchiso checkpoint: it holds objects a "
                            f"checkpoint may not hold ({os.system.__module__}.system); not loaded"),
    "evil-pickle": case("plan --resume {d}/evil.pkl", "--resume '{d}/evil.pkl': not a torchiso "),
    "plain-pickle": case("compare --resume {d}/plain.pkl", "--resume '{d}/plain.pkl': not a torchiso"),
    "cut-empty": case("plan --resume {d}/cut0.pt",
                      "--resume '{d}/cut0.pt': truncated or corrupt checkpoint (the file is empty)"),
    "cut-half": case("plan --resume {d}/cut-half.pt",
                     "--resume '{d}/cut-half.pt': truncated or corrupt checkpoint ("),
    "cut-10": case("plan --resume {d}/cut-10.pt",
                   "--resume '{d}/cut-10.pt': truncated or corrupt checkpoint ("),
    "no-file": case("plan --resume {d}/nope.pt", "--resume '{d}/nope.pt': the file does not exist"),
    # each number names its own flag and value
    "plan-seed": case("plan --case 1 --seed -1", "--seed: must be >= 0, got -1"),
    "plan-seed-big": case("plan --case 1 --seed 9223372036854775808", "--seed: must be <= "),
    "compare-seed": case("compare --seed -1", "--seed: must be >= 0, got -1"),
    "bench-seed": case("bench --seed -1", "--seed: must be >= 0, got -1"),
    "bbob-seed": case("bbob --out {d}/coco --seed -1", "--seed: must be >= 0, got -1"),
    "plan-pop": case("plan --case 1 --pop 1", "--pop: gwo needs at least 2 individuals per UAV, got 1"),
    "plan-pop-de": case("plan --case 1 --algorithm de --pop 3",
                        "--pop: de needs at least 4 individuals per UAV, got 3"),
    "compare-pop": case("compare --algorithms all --pop 3",
                        "--pop: de needs at least 4 individuals per UAV, got 3"),
    "bench-pop": case("bench --pop 1", "--pop: iso needs at least 2 individuals, got 1"),
    "bbob-pop": case("bbob --out {d}/coco --pop 3", "--pop: must be an integer >= 4, got 3"),
    "plan-iters": case("plan --case 1 --iters 0", "--iters: must be >= 1, got 0"),
    "plan-waypoints": case("plan --case 1 --waypoints 0", "--waypoints: must be >= 1, got 0"),
    "plan-rrd-every": case("plan --case 1 --rrd-every 0", "--rrd-every: must be >= 1, got 0"),
    "plan-checkpoint-every": case("plan --case 1 --checkpoint-every 0",
                                  "--checkpoint-every: must be >= 1, got 0"),
    "plan-polish": case("plan --case 1 --polish -1", "--polish: must be >= 0, got -1"),
    "plan-dist-timeout": case("plan --case 1 --dist-timeout nan", "--dist-timeout: must be a finite"),
    "plan-case": case("plan --case 4", "--case: invalid choice: 4"),
    "compare-runs": case("compare --runs 0", "--runs: must be >= 1, got 0"),
    "compare-iters": case("compare --iters 0", "--iters: must be >= 1, got 0"),
    "compare-waypoints": case("compare --waypoints 0", "--waypoints: must be >= 1, got 0"),
    "compare-polish": case("compare --polish -1", "--polish: must be >= 0, got -1"),
    "compare-checkpoint-every": case("compare --checkpoint-every 0",
                                     "--checkpoint-every: must be >= 1, got 0"),
    "compare-dist-timeout": case("compare --dist-timeout 0", "--dist-timeout: must be a finite"),
    "compare-case": case("compare --case 0", "--case: invalid choice: 0"),
    "compare-pop-0": case("compare --pop 0", "--pop: must be >= 1, got 0"),
    "plan-fly": case("plan --case 1 --fly -1", "--fly: must be >= 0, got -1"),
    "plan-fly-gust": case("plan --case 1 --fly 2 --fly-gust -1", "--fly-gust: must be a finite number >= 0"),
    "fly-draws": case("fly r.json --draws 0", "--draws: must be >= 1, got 0"),
    "fly-gust": case("fly r.json --gust nan", "--gust: must be a finite number >= 0"),
    "fly-dt": case("fly r.json --dt 0.2", "--dt: must be in [0.01, 0.1] s (100 to 10 Hz), got '0.2'"),
    "fly-wind": case("fly r.json --wind -5 90", "--wind: must be a finite number >= 0, got '-5'"),
    "fly-seed": case("fly r.json --seed -1", "--seed: must be >= 0, got -1"),
    "fly-case": case("fly r.json --case 4", "--case: invalid choice: 4"),
    "mission-budget": case("mission --case 3 --replan-budget 0",
                           "--replan-budget: must be a finite number > 0, got '0'"),
    "mission-iters": case("mission --case 3 --replan-iters 0", "--replan-iters: must be >= 1, got 0"),
    "mission-pop": case("mission --case 3 --pop 0", "--pop: must be >= 1, got 0"),
    "mission-first-iters": case("mission --case 3 --iters -2", "--iters: must be >= 1, got -2"),
    "mission-dt": case("mission --case 3 --dt 1", "--dt: must be in [0.01, 0.1] s (100 to 10 Hz)"),
    "mission-case": case("mission --case 5", "--case: invalid choice: 5"),
    "mission-seed": case("mission --case 3 --seed -4", "--seed: must be >= 0, got -4"),
    "mission-checkpoint-every": case("mission --case 3 --checkpoint-every 0",
                                     "--checkpoint-every: must be >= 1, got 0"),
    "mission-events": case("mission --case 3 --events {d}/nope.toml",
                           "--events '{d}/nope.toml': the file does not exist"),
    "fly-result": case("fly {d}/nope.json", "RESULT.json '{d}/nope.json': the file does not exist"),
    "bench-runs": case("bench --runs 0", "--runs: must be >= 1, got 0"),
    "bench-iters": case("bench --iters 0", "--iters: must be >= 1, got 0"),
    "bench-dim": case("bench --dim 0", "--dim: must be >= 1, got 0"),
    "bench-checkpoint-every": case("bench --checkpoint-every 0",
                                   "--checkpoint-every: must be >= 1, got 0"),
    "bbob-budget": case("bbob --out {d}/coco --budget-multiplier 0", "--budget-multiplier: must be"),
    "bbob-budget-small": case("bbob --out {d}/coco --budget-multiplier 0.1",
                              "--budget-multiplier: 0.1 x D leaves no evaluation at D = 2"),
    "bbob-dims": case("bbob --out {d}/coco --dims 7", "--dims: 7 is not a bbob dimension"),
    "bbob-instances": case("bbob --out {d}/coco --instances 0", "--instances: 0 is not a bbob instance"),
    "bbob-functions": case("bbob --out {d}/coco --functions 25", "--functions: 25 is not a bbob function"),
    # a missing optional module: the extra and the pip package to install
    "bbob-no-cocoex": case("bbob --out {d}/coco",
                           'needs the module cocoex: pip install "torchiso[bbob]" '
                           "(or pip install coco-experiment)", missing="cocoex"),
    "compare-no-matplotlib": case("compare --plot {d}/f.png",
                                  "--plot '{d}/f.png': drawing the figures needs the module "
                                  'matplotlib: pip install "torchiso[plots]"', missing="matplotlib"),
}


class Payload:
    """Unpickled, it runs a shell command: one that only writes a marker file."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f'echo ran > "{self.marker}"',)


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    """A real checkpoint cut at three lengths, two malicious pickles (one a torch.save file) and a
    harmless one, and for each module in ``missing`` a stand-in that fails on import."""
    d = tmp_path_factory.mktemp("bad")
    ck = d / "ck.pt"
    assert main(["plan", "--case", "1", "--iters", "2", "--pop", "4", "--quiet",
                 "--checkpoint", str(ck)]) in (0, 1)
    data = ck.read_bytes()
    for name, length in (("cut0", 0), ("cut-half", len(data) // 2), ("cut-10", len(data) - 10)):
        (d / f"{name}.pt").write_bytes(data[:length])
    payload = Payload(d / "ran")
    torch.save({"format": "torchiso.checkpoint", "version": 1, "kind": "plan", "x": payload},
               d / "evil.pt")
    (d / "evil.pkl").write_bytes(pickle.dumps(payload))
    (d / "plain.pkl").write_bytes(pickle.dumps({"format": "torchiso.checkpoint"}))
    for module in {c.missing for c in CASES.values()} - {None}:
        (d / "missing" / module).mkdir(parents=True)
        message = f"No module named {module!r}"
        (d / "missing" / module / "__init__.py").write_text(
            f"raise ModuleNotFoundError({message!r}, name={module!r})\n")
    return d


class Ran(NamedTuple):
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture(scope="module")
def results(files) -> dict[str, Ran]:
    cases = [{"name": name, "argv": [a.format(d=files) for a in c.argv], "cwd": str(files),
              "path_first": str(files / "missing") if c.missing else None, "missing": c.missing}
             for name, c in CASES.items()]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH"))
                                                       if p)}
    proc = subprocess.run([sys.executable, str(Path(__file__).with_name("cli_forks.py"))],
                          input=json.dumps(cases), capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    ran = json.loads(proc.stdout)
    assert ran["startup_stderr"] == ""  # the command line's import says nothing
    assert ran["imported_before_fork"] == []  # the stand-ins of missing modules are what loads
    return {name: Ran(**r) for name, r in ran["results"].items()}


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_is_one_line_naming_it_exit_2_before_any_work(results, files, name):
    proc = results[name]
    err = proc.stderr
    assert proc.returncode == 2, err
    assert err.endswith("\n") and err.count("\n") == 1 and err.strip(), err
    assert CASES[name].needle.format(d=files) in err
    assert "\x1b" not in err and "Traceback" not in err and "site-packages" not in err
    assert "Warning" not in err
    assert proc.stdout == ""  # no work started: no progress, no result, no library chatter
    assert not (files / "coco").exists() and not (files / "f.png").exists()


def test_the_malicious_pickles_never_ran_yet_would_have(results, files):
    """The payload is live (a plain unpickle runs it), and no command above ran it."""
    assert all(r.returncode == 2 for r in results.values())
    marker = files / "ran"
    assert not marker.exists()
    pickle.loads((files / "evil.pkl").read_bytes())
    assert marker.read_text().strip() == "ran"
    marker.unlink()
    torch.load(files / "evil.pt", weights_only=False)
    assert marker.exists()
    marker.unlink()


def test_every_numeric_flag_has_a_bad_value_above():
    """A flag that takes a number (or a list of them) is exercised by a case of its command."""
    parser = build_parser()
    commands = next(a for a in parser._actions if a.dest == "command").choices
    covered = {(c.argv[0], a) for c in CASES.values() for a in c.argv if a.startswith("--")}
    textual = {"csv_list", "device_arg", "str"}
    for command, sub in commands.items():
        for action in sub._actions:
            if action.type is None or getattr(action.type, "__name__", "") in textual:
                continue
            flag = max(action.option_strings, key=len)
            assert (command, flag) in covered, f"torchiso {command} {flag} has no bad-value case"
