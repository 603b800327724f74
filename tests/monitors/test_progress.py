"""The progress bar reads its status at the first generation and then by the clock, not by the
generation count: for a planner each read evaluates the representatives' history."""

from __future__ import annotations

import io
import re
from types import SimpleNamespace

from torchiso.monitors import progress
from torchiso.monitors.progress import ProgressBar


def test_the_status_is_read_at_the_first_generation_then_once_per_interval(monkeypatch):
    clock = {"now": 100.0}
    monkeypatch.setattr(progress.time, "monotonic", lambda: clock["now"])
    reads = []
    bar = ProgressBar("t", lambda run: reads.append(run.generation) or f"best={run.generation}", total=40)
    run = SimpleNamespace(generation=0, iters=40)
    bar.on_attach(run)
    bar.bar.fp = io.StringIO()  # keep the test's stderr clean
    for g in range(1, 41):
        run.generation = g
        clock["now"] += 0.125  # a generation takes 1/8 s (exact in binary)
        bar.on_generation(run)
    bar.close()
    every = round(progress.STATUS_EVERY_S / 0.125)
    assert reads == [1, *range(1 + every, 41, every)]
    assert reads == [1, 5, 9, 13, 17, 21, 25, 29, 33, 37]


def _untimed(report: str) -> str:
    return re.sub(r"\d+\.\d+ s\b", "T s", report)


def test_a_short_plan_reads_its_history_once_for_the_bar(monkeypatch, capsys):
    """Case 3's default plan shows its best at generation 1 only, and the result is that of a quiet
    plan."""
    from torchiso.cli.main import main
    from torchiso.uav.planner import Planner

    monkeypatch.setattr(progress, "STATUS_EVERY_S", 3600.0)
    settles = []
    inner = Planner._settle

    def counted(self):
        settles.append(bool(self._pending))
        inner(self)

    monkeypatch.setattr(Planner, "_settle", counted)
    assert main(["plan", "--case", "3", "--iters", "30"]) == 0
    loud = _untimed(capsys.readouterr().out)
    with_bar = sum(settles)
    settles.clear()
    assert main(["plan", "--case", "3", "--iters", "30", "--quiet"]) == 0
    assert _untimed(capsys.readouterr().out) == loud  # same plan, same report
    assert with_bar == sum(settles) + 1  # the bar's one read at generation 1
    assert with_bar <= 3  # the bar, the report; not one evaluation every tenth generation
