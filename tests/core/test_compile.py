"""The compiled fitness path: same values as eager, and an eager fallback with a warning."""

import functools
import warnings

import pytest
import torch

from torchiso.core.box import Box
from torchiso.core.compile import maybe_compile
from torchiso.uav import Scenario
from torchiso.uav.cost import fleet_fitness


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


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_compiled_fleet_fitness_equals_eager(dtype, device):
    sc = Scenario.paper_case(3)
    enc = sc.encoding()
    box = Box(*enc.bounds(device, dtype))  # one box per UAV
    g = torch.Generator(device=device).manual_seed(0)
    x = box.uniform(40, g)  # (U, 40, D)
    reps = box.uniform(1, g).squeeze(-2)  # (U, D)
    eager = fleet_fitness(sc, x, reps, encoding=enc)
    torch._dynamo.reset()
    fn = maybe_compile(functools.partial(fleet_fitness, sc, encoding=enc), True, dynamic=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        compiled = fn(x, reps)
    if any("running eagerly" in str(w.message) for w in caught):
        pytest.skip("torch.compile has no working backend here")
    tol = dict(rtol=1e-5, atol=1e-6) if dtype == torch.float32 else dict(rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(compiled, eager, **tol)
    torch._dynamo.reset()
