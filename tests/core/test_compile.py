"""maybe_compile: the function itself when disabled, an eager fallback with a warning, the
compile statistics; the break-even rule and the persistent cache directory (the compiled UAV
fitness against eager is in tests/uav/test_compiled_fitness.py)."""

import os
import warnings

import pytest
import torch

from torchiso.core.compile import (
    BREAK_EVEN_EVALUATIONS,
    CompileStats,
    maybe_compile,
    repays_compile,
    use_persistent_cache,
)


def _double(x):
    return 2 * x


def test_disabled_is_the_function_itself():
    assert maybe_compile(_double, False) is _double


def test_falls_back_when_compile_is_unavailable(monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("no backend here")

    monkeypatch.setattr(torch, "compile", broken)
    with pytest.warns(RuntimeWarning, match="running eagerly"):
        fn = maybe_compile(_double, True)
    assert fn is _double


def test_falls_back_when_the_compiled_call_fails(monkeypatch):
    def compiled_but_failing(fn, **kwargs):
        def call(*args):
            raise RuntimeError("backend failed at the first call")
        return call

    monkeypatch.setattr(torch, "compile", compiled_but_failing)
    fn = maybe_compile(_double, True)
    x = torch.arange(3.0)
    with pytest.warns(RuntimeWarning, match="running eagerly"):
        assert torch.equal(fn(x), 2 * x)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once; then plain eager calls
        assert torch.equal(fn(x), 2 * x)


def _fake_compile(hits: int, misses: int):
    """A torch.compile stand-in whose first call counts one compiled graph and the given FX graph
    cache hits and misses in torch's counters, as Inductor does."""
    from torch._dynamo.utils import counters

    def compile(fn, **kwargs):
        calls = []

        def call(*args):
            if not calls:
                counters["stats"]["unique_graphs"] += 1
                counters["inductor"]["fxgraph_cache_hit"] += hits
                counters["inductor"]["fxgraph_cache_miss"] += misses
            calls.append(1)
            return fn(*args)
        return call
    return compile


@pytest.mark.parametrize(("hits", "misses", "cache"), [(0, 2, "cold"), (2, 0, "warm"),
                                                       (1, 1, "partly warm"), (0, 0, "off")])
def test_stats_count_the_compiling_call_and_the_cache(monkeypatch, hits, misses, cache):
    monkeypatch.setattr(torch, "compile", _fake_compile(hits, misses))
    fn = maybe_compile(_double, True)
    assert fn.compile_stats == CompileStats()
    for _ in range(3):
        assert torch.equal(fn(torch.ones(2)), torch.full((2,), 2.0))
    stats = fn.compile_stats
    assert (stats.graphs, stats.cache_hits, stats.cache_misses) == (1, hits, misses)
    assert stats.seconds > 0
    assert stats.cache == cache
    assert stats.summary() == f"compiled the fitness in {stats.seconds:.1f} s (cache: {cache})"


def test_break_even():
    assert not repays_compile(BREAK_EVEN_EVALUATIONS - 1)
    assert repays_compile(BREAK_EVEN_EVALUATIONS)
    assert not repays_compile(50 * 100 * 6)  # the default plan of case 3
    assert repays_compile(10, break_even=10)


def test_persistent_cache_is_per_user_under_the_cache_home(monkeypatch, tmp_path):
    monkeypatch.delenv("TORCHINDUCTOR_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    directory = use_persistent_cache()
    assert directory == tmp_path / "torchiso" / "inductor" and directory.is_dir()
    assert os.environ["TORCHINDUCTOR_CACHE_DIR"] == str(directory)
    from torch._inductor.runtime.cache_dir_utils import cache_dir

    assert cache_dir() == str(directory)  # what Inductor reads


def test_persistent_cache_keeps_a_directory_the_user_set(monkeypatch, tmp_path):
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path / "mine"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert use_persistent_cache() == tmp_path / "mine"
    assert os.environ["TORCHINDUCTOR_CACHE_DIR"] == str(tmp_path / "mine")
    assert not (tmp_path / "xdg").exists()


def test_persistent_cache_falls_back_to_torch_default(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")  # a file where the cache home should be: the directory cannot be made
    monkeypatch.delenv("TORCHINDUCTOR_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    from torch._inductor.runtime.cache_dir_utils import default_cache_dir

    assert str(use_persistent_cache()) == default_cache_dir()
    assert "TORCHINDUCTOR_CACHE_DIR" not in os.environ
