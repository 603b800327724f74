"""maybe_compile: the function itself when disabled, and an eager fallback with a warning (the
compiled UAV fitness against eager is in tests/uav/test_compiled_fitness.py)."""

import warnings

import pytest
import torch

from torchiso.core.compile import maybe_compile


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
