"""The README as written: every command and snippet of README.md runs as shown on a CPU-only
machine, and its Commands list names the options and defaults that ``--help`` and the code have.

Every fenced block of README.md is exactly one of:

- ``bash``: run as a bash script (``set -eo pipefail``) in a temporary directory;
- ``python``: run in a fresh interpreter there;
- untagged, first line ``$ command``: the command is run there, the rest is its sample output;
- untagged otherwise: the sample output of the block ``SAMPLES`` names, checked with that block;
- ``toml``: the file ``FILES`` names, character for character;
- listed in ``SKIP``, with the reason it is not run here.

A block that is none of these fails, so that a new block cannot go untested; so does a table entry
that names no block, or more than one (an entry names a block by a piece of its text). ``SIZES``
cuts sizes in the command text where a run would take long, ``INSTALLS`` takes out the install
(what ``.ci/run`` does); each must apply somewhere. A sample output is checked for its sections
(the line starts ``SAMPLES`` lists, which the sample must have too), not for its numbers: those
follow the CPU's vector instructions, and the README says which machine printed them.

The temporary directory links the repository's ``examples/`` (the README's paths are those of a
clone). ``torchiso`` and ``python`` there are this interpreter on this checkout, with one intra-op
thread (what the README advises on a shared CPU) and no GPU visible.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from torchiso.algorithms.registry import ALGORITHMS
from torchiso.cli.main import build_parser
from torchiso.uav import Scenario

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
TIMEOUT_S = 300  # one block's run; an idle 2-core machine takes 2-5 s a block

# --- what is done with each block (keys: a piece of the block's text) --------------------------
SKIP = {
    "python -m pytest\n": "the whole suite, this test among it (.ci/run runs it)",
    "torchrun --nproc_per_node 2": "several processes and machines (torchrun, CUDA, NCCL); "
                                   "tests/cli/test_cli_torchrun.py runs plan and compare under torchrun",
}
# the install is what .ci/run does; what follows it on the line is run
INSTALLS = ('pip install -e ".[dev]" && ',)
# sizes that would take long, cut (a value followed by another digit is not matched)
SIZES = {"--pop 10000": "--pop 8", "--iters 100000": "--iters 3"}
FILES = {'name = "paper case 1"': "examples/scenario_example.toml"}


@dataclasses.dataclass(frozen=True)
class Sample:
    """A sample output: the key of the block whose run printed it (``None``: the ``$`` line of its
    own block), and the starts of the lines that both the sample and the run must have."""

    of: str | None
    sections: tuple[str, ...]


PLAN_SECTIONS = ("Number    Range/km               Flight time/s", "Time intersection: [", "Cost: total ",
                 "Feasibility: OK (dense check: terrain clearance, planning space, time windows, "
                 "common arrival speeds, separation)")
SAMPLES = {
    "paper case 3 - GWO, seed 0": Sample("torchiso plan --case 3 --out result.json",
                                         ("paper case 3 - GWO, seed 0, 100 generations, ", *PLAN_SECTIONS)),
    "$ torchiso plan --scenario examples/jacksboro.toml": Sample(
        None, ("Jacksboro ridges - GWO, seed 0, 100 generations, ", *PLAN_SECTIONS,
               "wrote 9 files to missions/ (arrival at ")),
}


@dataclasses.dataclass(frozen=True)
class Expect:
    """What a run must leave: ``files`` in its directory, JSON ``fields`` in them; ``runs`` times
    in the same directory, the JSON file ``same`` each time the same but for its wall time."""

    files: tuple[str, ...] = ()
    fields: dict[str, dict] = dataclasses.field(default_factory=dict)
    runs: int = 1
    same: str | None = None


EXPECT = {
    # the default engine the README states
    "torchiso plan --case 3 --out result.json": Expect(
        files=("result.json", "case3.rrd"), fields={"result.json": {"case": 3, "algorithm": "gwo"}}),
    # the job requeued: the second run resumes the first's checkpoint
    "# a Slurm job that may be preempted": Expect(files=("case3.ckpt", "r.json"), runs=2, same="r.json"),
    "$ torchiso plan --scenario examples/jacksboro.toml": Expect(files=("missions/fleet.geojson",)),
    'RerunRecorder("case3.rrd"': Expect(files=("case3.rrd",)),
}


# --- the blocks ----------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Block:
    lang: str
    text: str
    line: int  # of the opening fence, from 1

    def has(self, key: str) -> bool:
        return key in self.text


def readme_blocks() -> list[Block]:
    blocks = []
    for m in re.finditer(r"^```(\w*)\n(.*?)^```$", README, re.S | re.M):
        blocks.append(Block(m.group(1), m.group(2), README.count("\n", 0, m.start()) + 1))
    return blocks


BLOCKS = readme_blocks()
TABLES = {"SKIP": SKIP, "FILES": FILES, "SAMPLES": SAMPLES, "EXPECT": EXPECT}


def entry(table: dict, block: Block):
    keys = [k for k in table if block.has(k)]
    return table[keys[0]] if keys else None


def sized(text: str) -> str:
    for old in INSTALLS:
        text = text.replace(old, "")
    for old, new in SIZES.items():
        text = re.sub(re.escape(old) + r"(?!\d)", new, text)
    return text


def kind(block: Block) -> str:
    """What the test does with the block; a block that is neither runnable nor listed fails."""
    if entry(SKIP, block) is not None:
        return "skip"
    if block.lang in ("bash", "python"):
        return block.lang
    if block.lang == "toml" and entry(FILES, block) is not None:
        return "file"
    if block.lang == "" and block.text.startswith("$ "):
        return "prompt"
    if block.lang == "" and entry(SAMPLES, block) is not None:
        return "sample"
    pytest.fail(f"README.md line {block.line}: a ```{block.lang} block that is neither run nor listed "
                "(add it to SKIP with the reason, or to FILES / SAMPLES)")


def test_every_entry_names_one_block():
    for name, table in TABLES.items():
        for key in table:
            lines = [b.line for b in BLOCKS if b.has(key)]
            assert len(lines) == 1, f"{name}[{key!r}] names the blocks at README.md lines {lines}"
    for key, sample in SAMPLES.items():
        if sample.of is not None:
            (runner,) = [b for b in BLOCKS if b.has(sample.of)]
            assert kind(runner) in ("bash", "python", "prompt"), f"SAMPLES[{key!r}] is of a block not run"
    run = [b.text for b in BLOCKS if kind(b) in ("bash", "python", "prompt")]
    for old in (*INSTALLS, *SIZES):
        assert any(re.search(re.escape(old) + r"(?!\d)", t) for t in run), f"{old!r} cuts nothing"
    for text in map(sized, run):
        assert "pip install" not in text, f"an install that is not in INSTALLS: {text!r}"


# --- running them --------------------------------------------------------------------------------
def workplace(tmp_path: Path) -> tuple[Path, dict[str, str]]:
    """A directory with the README's relative paths, and the environment of its commands."""
    work, bin_dir = tmp_path / "work", tmp_path / "bin"
    work.mkdir()
    bin_dir.mkdir()
    (work / "examples").symlink_to(ROOT / "examples")
    for name, argv in (("python", f'"{sys.executable}"'), ("torchiso", f'"{sys.executable}" -m torchiso')):
        shim = bin_dir / name
        shim.write_text(f'#!/bin/sh\nexec {argv} "$@"\n')
        shim.chmod(0o755)
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
           "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "CUDA_VISIBLE_DEVICES": ""}
    return work, env


def run(block: Block, work: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    k = kind(block)
    if k == "python":
        script = work.parent / f"readme_line{block.line}.py"
        script.write_text(sized(block.text))
        argv = [sys.executable, str(script)]
    else:
        text = block.text.splitlines()[0][2:] if k == "prompt" else block.text
        argv = ["bash", "-c", "set -eo pipefail\n" + sized(text)]
    return subprocess.run(argv, cwd=work, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)


def check_sample(sample: Sample, shown: str, printed: str) -> None:
    for start in sample.sections:
        assert any(line.startswith(start) for line in shown.splitlines()), \
            f"the README's sample has no line starting {start!r}"
        assert any(line.startswith(start) for line in printed.splitlines()), \
            f"the run printed no line starting {start!r}:\n{printed}"


def without_time(record: dict) -> dict:
    return {k: v for k, v in record.items() if k != "seconds"}


@pytest.mark.parametrize("block", BLOCKS, ids=[f"line{b.line}-{b.lang or 'text'}" for b in BLOCKS])
def test_block(block, tmp_path):
    k = kind(block)
    if k == "skip":
        pytest.skip(entry(SKIP, block))
    if k == "file":
        assert block.text == (ROOT / entry(FILES, block)).read_text()
        return
    if k == "sample":  # its run is checked with the block that prints it
        sample = entry(SAMPLES, block)
        check_sample(sample, block.text, block.text)
        return
    expect = entry(EXPECT, block) or Expect()
    work, env = workplace(tmp_path)
    records = []
    for _ in range(expect.runs):
        proc = run(block, work, env)
        assert proc.returncode == 0, f"exit {proc.returncode}:\n{proc.stdout}\n{proc.stderr[-3000:]}"
        if expect.same:
            records.append(without_time(json.loads((work / expect.same).read_text())))
    assert all(r == records[0] for r in records)
    for name in expect.files:
        assert (work / name).is_file(), f"{name} was not written"
    for name, fields in expect.fields.items():
        record = json.loads((work / name).read_text())
        assert {f: record[f] for f in fields} == fields
    own = entry(SAMPLES, block) if k == "prompt" else None
    if own is not None:
        check_sample(own, block.text.split("\n", 1)[1], proc.stdout)
    for key, sample in SAMPLES.items():
        if sample.of is not None and block.has(sample.of):
            (shown,) = [b.text for b in BLOCKS if b.has(key)]
            check_sample(sample, shown, proc.stdout)


# --- the Commands list against --help -----------------------------------------------------------
def commands_list() -> tuple[str, dict[str, str]]:
    """The Commands section, whitespace joined: the text before the list, and each command's item."""
    section = README.split("\n## Commands\n", 1)[1].split("\n## ", 1)[0]
    head, *items = re.split(r"\n- \*\*`torchiso (\w+)`\*\* ", section)
    pairs = zip(items[::2], items[1::2], strict=True)
    return " ".join(head.split()), {name: " ".join(text.split()) for name, text in pairs}


def subparsers() -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


REQUIRED = {"bbob": ["--out", "coco"], "fly": ["result.json"]}
METAVAR = re.compile(r"[A-Z]+(\.[a-z]+)?")


def stated(text: str) -> list[tuple[str, str | None]]:
    """The options a text names, each with the default it states (``None``: none). Code followed
    by ``(the default...)`` or ``(default...)`` states defaults: a value after an option
    (``--pop 50``), or, for the last option of the code, the value after ``default``
    (``--rrd-every K`` (default 1)); a metavariable (``FILE.json``, ``K``) or a choice (``a|b``) is
    no value."""
    found = []
    for span in re.finditer(r"`(--[^`]*)`( \((?:the )?default(?:s)?(?: `?([^`;:),]+)`?)?)?", text):
        tokens, says_default, after = span.group(1).split(), span.group(2) is not None, span.group(3)
        last = max(i for i, tok in enumerate(tokens) if tok.startswith("--"))
        for i, tok in enumerate(tokens):
            if not tok.startswith("--"):
                continue
            value = tokens[i + 1] if i + 1 < len(tokens) and not tokens[i + 1].startswith("--") else None
            if value is not None and (METAVAR.fullmatch(value) or "|" in value):
                value = None
            if value is None and i == last and after:
                value = after.strip()
            found.append((tok, value if says_default else None))
    return found


def check_default(parser: argparse.ArgumentParser, name: str, flag: str, value: str) -> None:
    base = [name, *REQUIRED.get(name, [])]
    dest = parser._option_string_actions[flag].dest
    given = vars(build_parser().parse_args([*base, flag, value]))[dest]
    default = vars(build_parser().parse_args(base))[dest]
    assert given == default, f"README: torchiso {name} {flag} defaults to {value!r}; --help: {default!r}"


def test_commands_list_states_the_options_and_defaults_of_help():
    head, items = commands_list()
    parsers = subparsers()
    assert set(items) == set(parsers), "every command has its item in the Commands list"
    for name, text in items.items():
        for flag, value in stated(text):
            assert flag in parsers[name]._option_string_actions, f"torchiso {name} has no {flag}"
            if value is not None:
                check_default(parsers[name], name, flag, value)
    for flag, value in stated(head):  # the options several commands share
        having = [n for n, p in parsers.items() if flag in p._option_string_actions]
        assert having, f"no command has {flag}"
        for name in having if value is not None else ():
            check_default(parsers[name], name, flag, value)


def test_every_option_of_help_is_in_the_readme():
    for name, parser in subparsers().items():
        for flag in parser._option_string_actions:
            if flag.startswith("--") and flag != "--help":
                assert re.search(re.escape(flag) + r"(?![\w-])", README), f"torchiso {name} {flag}"


def test_plan_lists_every_registered_algorithm():
    _, items = commands_list()
    listed = re.search(r"any registered algorithm: ([^)]*)\)", items["plan"]).group(1)
    assert re.findall(r"`([\w-]+)`", listed) == list(ALGORITHMS)


def test_the_quoted_scenario_error(tmp_path):
    quoted = re.search(r"naming the field, e\.g\. `([^`]*)`", " ".join(README.split())).group(1)
    text = (ROOT / "examples" / "scenario_example.toml").read_text()
    bad = tmp_path / "my.toml"
    bad.write_text(text.replace("start = [1000.0, 1000.0, 0.0]", "start = [-5.0, 1000.0, 0.0]", 1))
    with pytest.raises(ValueError) as err:
        Scenario.from_file(bad)
    assert str(err.value) == quoted
