"""ISO-TI: with its changes undone it is the paper's ISO draw for draw; with them it converges
wherever the optimum is; bad parameters are one-line errors."""

import pytest
import torch

import torchiso

PAPER = {"levy_length": "origin", "levy_scale": 0.01, "lead": "paper", "greedy": False}


def run(alg, shift, iters=200, **kw):
    return torchiso.minimize(lambda x: ((x - shift) ** 2).sum(-1), -10.0, 10.0, alg, 20, iters,
                             dim=5, batch_shape=(3,), seed=1, dtype=torch.float64, **kw)


def test_undone_is_the_paper_iso():
    a, b = run("iso", 1.0, iters=30), run("iso-ti", 1.0, iters=30, **PAPER)
    assert torch.equal(a.best_x, b.best_x) and torch.equal(a.history, b.history)


def test_translation_invariant_convergence():
    # the paper's Lévy step |X| stalls the flock near a shifted optimum; the spread does not
    at0, at4 = run("iso-ti", 0.0).best_f, run("iso-ti", 4.0).best_f
    assert at0.max() < 1e-8 and at4.max() < 1e-8
    assert run("iso", 4.0).best_f.min() > 1e-6


def test_greedy_keeps_each_sheep_best():
    opt = torchiso.get_algorithm("iso-ti")(-5.0, 5.0, 10, iters=20, dim=3, seed=0, dtype=torch.float64)
    f_prev = None
    for _ in range(6):
        opt.step(lambda x: (x ** 2).sum(-1))
        if f_prev is not None:
            assert (opt.state.f <= f_prev).all()
        f_prev = opt.state.f.clone()


@pytest.mark.parametrize(("kw", "needle"), [({"levy_length": "x"}, "levy_length"),
                                            ({"lead": "y"}, "lead"), ({"greedy": 1}, "greedy")])
def test_bad_params(kw, needle):
    with pytest.raises(ValueError, match=needle) as exc:
        torchiso.get_algorithm("iso-ti")(-1.0, 1.0, 10, dim=2, **kw)
    assert "\n" not in str(exc.value)
