"""``--compile``: the warning when a run cannot repay its compilation (before any work), the
persistent compile cache, and what ``--help`` says of its cost (no compilation here)."""

import argparse
import os

import pytest

from torchiso.cli import main
from torchiso.cli import plan as plan_cli
from torchiso.cli.common import compile_warning, prepare_compile
from torchiso.cli.main import build_parser
from torchiso.core.compile import BREAK_EVEN_EVALUATIONS


def test_warning_below_the_break_even_only():
    message = compile_warning(50 * 100 * 6)  # the default plan of case 3
    assert message is not None and "\n" not in message
    assert message.startswith("warning: --compile: 30,000 evaluations (pop x iters x UAVs)")
    assert compile_warning(BREAK_EVEN_EVALUATIONS - 1) is not None
    assert compile_warning(BREAK_EVEN_EVALUATIONS) is None


@pytest.fixture
def cache_home(monkeypatch, tmp_path):
    monkeypatch.delenv("TORCHINDUCTOR_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    return tmp_path / "torchiso" / "inductor"


def test_prepare_compile_sets_the_cache_and_warns(cache_home, capsys):
    prepare_compile(True, 30_000)
    assert os.environ["TORCHINDUCTOR_CACHE_DIR"] == str(cache_home)
    err = capsys.readouterr().err
    assert err == compile_warning(30_000) + "\n"
    prepare_compile(True, BREAK_EVEN_EVALUATIONS)
    prepare_compile(True)  # no estimate: no warning
    assert capsys.readouterr().err == ""


def test_prepare_compile_does_nothing_without_compile(cache_home, capsys):
    prepare_compile(False, 30_000)
    assert "TORCHINDUCTOR_CACHE_DIR" not in os.environ
    assert capsys.readouterr().err == ""


def test_plan_warns_before_any_work(cache_home, monkeypatch, capsys):
    def no_planner(*args, **kwargs):  # the work would start here
        raise ValueError("stopped before the planner")

    monkeypatch.setattr(plan_cli, "Planner", no_planner)
    assert main(["plan", "--case", "3", "--pop", "7", "--iters", "11", "--compile", "--quiet"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == compile_warning(7 * 11 * 6)
    assert "stopped before the planner" in err[1]
    capsys.readouterr()
    assert main(["plan", "--case", "3", "--pop", "7", "--iters", "11", "--quiet"]) == 2
    assert "warning" not in capsys.readouterr().err  # no --compile, no warning


@pytest.mark.parametrize("command", ["plan", "compare"])
def test_help_states_the_cost_and_the_float_differences(command):
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    text = " ".join(sub.choices[command].format_help().split())
    assert "one-time compilation" in text
    assert "warm" in text and "cold" in text and "~/.cache/torchiso/inductor" in text
    assert "rounding level" in text and "may differ from eager" in text


def test_compare_warns_for_the_whole_study_before_any_work(cache_home, monkeypatch, capsys):
    from torchiso.cli import compare as compare_cli

    def no_study(*args, **kwargs):  # the work would start here
        raise ValueError("stopped before the study")

    monkeypatch.setattr(compare_cli, "run_comparison", no_study)
    with pytest.raises(ValueError, match="stopped before the study"):
        main(["compare", "--case", "3", "--algorithms", "gwo,pso", "--runs", "2", "--pop", "7",
              "--iters", "11", "--compile", "--quiet"])
    # the graph is compiled once, for the first algorithm, and serves the others
    err = capsys.readouterr().err.splitlines()
    assert err[0] == compile_warning(2 * 2 * 7 * 11 * 6, "algorithms x runs x pop x iters x UAVs")


def test_a_compiled_study_reports_each_algorithms_compilation(capsys):
    from torchiso.cli.common import report_study_compile
    from torchiso.core.compile import CompileStats
    from torchiso.studies.comparison import _compile_record

    assert _compile_record(None) == {}  # eager records keep their keys
    first = _compile_record(CompileStats(seconds=12.5, graphs=1, cache_misses=1))
    assert first == {"compile": {"seconds": 12.5, "graphs": 1, "cache": "cold"}}
    later = _compile_record(CompileStats())  # the graph of the first served it
    polished = {**first, "polish": {"steps": 5}}  # as _polished_record makes it
    report_study_compile({"algorithms": {"gwo": first, "pso": later, "gwo+polish": polished}})
    assert capsys.readouterr().err == "compiled the fitness: gwo 12.5 s (cold)\n"
    report_study_compile({"algorithms": {"gwo": {}}})
    assert capsys.readouterr().err == ""
