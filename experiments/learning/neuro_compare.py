"""Neuroevolution with torchiso against gradient descent and EvoTorch, at equal evaluations.

    python experiments/learning/neuro_compare.py [--seeds 3] [--part supervised|rollout|both]

(a) Supervised: a tanh MLP fits y = sin(2x) + 0.3 sin(7x) on 128 points (full-batch MSE). Every
    torchiso algorithm searches the flat weights (``ParameterSpace``, vmapped objective) against
    Adam on the same network from the same initial weights. Counting: one population member scored
    on the whole data set is one evaluation; one Adam step (forward and backward on the whole data
    set) is also counted as one evaluation, although it costs about three forward passes, so the
    count favours the population methods. Adam is reported at the same number of evaluations and at
    the same number of generations (one step per generation).
(b) Rollout: a 4-8-1 tanh policy balances a cart-pole (the classic dynamics, Euler steps of 20 ms,
    force 10 tanh(output)) from 8 fixed starts (uniform in ±0.1) for 200 steps; the return is the
    mean number of steps balanced (|x| < 2.4, |theta| < 12 degrees), at most 200. torchiso
    algorithms and EvoTorch SNES/PGPE (its ``NEProblem``, which evaluates one network at a time)
    get the same evaluations;
    also reported: after how many evaluations the best return first reached 200 (solved).

Prints markdown tables (mean ± std over seeds). Threads: set OMP_NUM_THREADS.
"""

from __future__ import annotations

import argparse
import logging
import math
import statistics
import time
from collections.abc import Callable

import torch
from torch import nn

import torchiso
from torchiso.algorithms import ALGORITHMS
from torchiso.problems.neuro import ParameterSpace, population_objective
from torchiso.workflows.polish import polish

DTYPE = torch.float32


def mean_std(values: list[float], fmt: str = ".3g") -> str:
    if len(values) < 2:
        return f"{values[0]:{fmt}}"
    return f"{statistics.mean(values):{fmt}} ± {statistics.stdev(values):{fmt}}"


def iters_for(alg: str, pop: int, evaluations: int) -> int:
    """Generations that spend at most ``evaluations``: the first generation is one round of ``pop``,
    each later one ``phases_per_generation`` rounds of what ``ask`` returns (IGWO asks 2N)."""
    opt = torchiso.get_algorithm(alg)(0.0, 1.0, pop, iters=10, dim=2, seed=0)
    opt.ask()
    opt.tell(torch.zeros(pop))
    per_generation = opt.ask().shape[-2] * opt.phases_per_generation
    return 1 + (evaluations - pop) // per_generation


def solve_cells(solves: list[int], seeds: int) -> str:
    median = f"{statistics.median(solves):.0f}" if solves else "—"
    return f"{len(solves)}/{seeds} | {median}"


def mlp(sizes: tuple[int, ...], seed: int) -> nn.Module:
    torch.manual_seed(seed)
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), nn.Tanh()]
    return nn.Sequential(*layers[:-1]).to(DTYPE)


# --- (a) supervised ----------------------------------------------------------------------------------
def supervised(seeds: int, pop: int, gens: int, hidden: tuple[int, ...], box_radius: float) -> None:
    X = torch.linspace(-1, 1, 128, dtype=DTYPE).unsqueeze(-1)
    Y = torch.sin(2 * X) + 0.3 * torch.sin(7 * X)
    sizes = (1, *hidden, 1)
    budget = pop * gens

    def loss(f: Callable) -> torch.Tensor:
        return ((f(X) - Y) ** 2).mean()

    P = ParameterSpace(mlp(sizes, 0)).size
    print(f"\n### (a) supervised: MLP {'-'.join(map(str, sizes))} (P = {P}), {budget} evaluations "
          f"per run (N = {pop} x {gens} generations), box = init weights ± {box_radius}, {seeds} seeds\n")
    print(f"initial MSE: {mean_std([loss(mlp(sizes, s)).item() for s in range(seeds)])} "
          f"(the variance of y is {Y.var(unbiased=False).item():.3g})\n")
    print("| method | final MSE | evaluations | seconds / generation (or / step) | seconds / run |")
    print("|---|---|---|---|---|")
    for alg in ALGORITHMS:
        finals, secs, per_gen = [], [], []
        iters = iters_for(alg, pop, budget)
        for seed in range(seeds):
            net = mlp(sizes, seed)
            space = ParameterSpace(net)
            lo, hi = space.box(radius=box_radius)
            obj = population_objective(net, loss, space)
            r = torchiso.minimize(obj, lo, hi, alg, pop, iters, seed=seed)
            finals.append(r.best_f.item())
            secs.append(r.seconds)
            per_gen.append(r.seconds / iters)
        print(f"| {alg.upper()} | {mean_std(finals)} | {r.evaluations} | {mean_std(per_gen, '.2g')} | "
              f"{mean_std(secs, '.2g')} |", flush=True)
    # polish: the same Adam, projected into the box, with the cosine decay; lr is relative to the box
    # width 2 * box_radius, so this is Adam's lr 1e-2 at the start
    finals, secs = [], []
    lr = 1e-2 / (2 * box_radius)
    for seed in range(seeds):
        net = mlp(sizes, seed)
        space = ParameterSpace(net)
        lo, hi = space.box(radius=box_radius)
        obj = population_objective(net, loss, space)
        r = polish(obj, space.center().unsqueeze(0), lo, hi, steps=budget, lr=lr)
        finals.append(r.f.item())
        secs.append(r.seconds)
    print(f"| polish (projected Adam, cosine), {budget} steps | {mean_std(finals)} | {budget} | "
          f"{mean_std([s / budget for s in secs], '.2g')} | {mean_std(secs, '.2g')} |", flush=True)
    for steps, label in ((gens, "equal generations"), (budget, "equal evaluations")):
        finals, secs = [], []
        for seed in range(seeds):
            net = mlp(sizes, seed)
            opt = torch.optim.Adam(net.parameters(), lr=1e-2)
            t = time.perf_counter()
            for _ in range(steps):
                opt.zero_grad(set_to_none=True)
                value = loss(net)
                value.backward()
                opt.step()
            secs.append(time.perf_counter() - t)
            with torch.no_grad():
                finals.append(loss(net).item())
        per = [s / steps for s in secs]
        print(f"| Adam lr 1e-2, {steps} steps ({label}) | {mean_std(finals)} | {steps} | "
              f"{mean_std(per, '.2g')} | {mean_std(secs, '.2g')} |", flush=True)


# --- (b) rollout ------------------------------------------------------------------------------------
def cartpole_starts() -> torch.Tensor:
    g = torch.Generator().manual_seed(123)
    return (torch.rand(8, 4, generator=g) * 0.2 - 0.1).to(DTYPE)


STARTS = cartpole_starts()
HORIZON = 200


def cartpole_return(policy: Callable) -> torch.Tensor:
    """Mean steps balanced over the fixed starts; fallen episodes stop counting (a mask, no ``break``)."""
    s = STARTS
    alive = torch.ones(s.shape[0], dtype=s.dtype)
    total = torch.zeros((), dtype=s.dtype)
    g, m_cart, m_pole, half_len, dt = 9.8, 1.0, 0.1, 0.5, 0.02
    m_total = m_cart + m_pole
    for _ in range(HORIZON):
        force = 10.0 * torch.tanh(policy(s)).squeeze(-1)
        x, v, th, w = s.unbind(-1)
        cos, sin = torch.cos(th), torch.sin(th)
        temp = (force + m_pole * half_len * w**2 * sin) / m_total
        acc_th = (g * sin - cos * temp) / (half_len * (4.0 / 3.0 - m_pole * cos**2 / m_total))
        acc_x = temp - m_pole * half_len * acc_th * cos / m_total
        s = torch.stack([x + dt * v, v + dt * acc_x, th + dt * w, w + dt * acc_th], -1)
        alive = alive * ((s[:, 0].abs() < 2.4) & (s[:, 2].abs() < 12 * math.pi / 180)).to(s.dtype)
        total = total + alive.mean()
    return total


def rollout(seeds: int, pop: int, gens: int, radius: float) -> None:
    sizes = (4, 8, 1)
    budget = pop * gens
    P = ParameterSpace(mlp(sizes, 0)).size
    print(f"\n### (b) rollout: cart-pole, policy {'-'.join(map(str, sizes))} (P = {P}), horizon "
          f"{HORIZON}, {STARTS.shape[0]} starts; {budget} evaluations per run (N = {pop} x {gens}), "
          f"box = init ± {radius}, {seeds} seeds; return = mean steps balanced (max {HORIZON})\n")
    print("| method | best return | solved (return 200) | evaluations to solve (median of solved) | "
          "evaluations | seconds / generation | seconds / run |")
    print("|---|---|---|---|---|---|---|")
    for alg in ALGORITHMS:
        finals, secs, per_gen, solves = [], [], [], []
        iters = iters_for(alg, pop, budget)
        for seed in range(seeds):
            net = mlp(sizes, seed)
            space = ParameterSpace(net)
            lo, hi = space.box(radius=radius)
            obj = population_objective(net, cartpole_return, space, maximize=True)
            first: list[int] = []

            def solved(o, first=first) -> None:
                if not first and o.best_f.item() <= -HORIZON:
                    first.append(o.evaluations)

            r = torchiso.minimize(obj, lo, hi, alg, pop, iters, seed=seed, callback=solved)
            finals.append(-r.best_f.item())
            solves += first
            secs.append(r.seconds)
            per_gen.append(r.seconds / iters)
        print(f"| {alg.upper()} | {mean_std(finals)} | {solve_cells(solves, seeds)} | {r.evaluations} | "
              f"{mean_std(per_gen, '.2g')} | {mean_std(secs, '.2g')} |", flush=True)
    evotorch_rows(seeds, pop, gens, sizes, radius)


def evotorch_rows(seeds: int, pop: int, gens: int, sizes: tuple[int, ...], radius: float) -> None:
    try:
        from evotorch.algorithms import PGPE, SNES
        from evotorch.neuroevolution import NEProblem
    except ImportError as err:  # optional: the comparison needs only torchiso
        print(f"| EvoTorch | not installed ({err}) | | | | | |")
        return
    import evotorch

    logging.getLogger("evotorch").setLevel(logging.WARNING)

    def make(name: str, problem: NEProblem, center: torch.Tensor):
        # the same centre as torchiso's box; step sizes of a quarter of the box radius, untuned
        if name == "SNES":
            return SNES(problem, popsize=pop, stdev_init=radius / 4, center_init=center)
        return PGPE(problem, popsize=pop, center_learning_rate=radius / 20, stdev_learning_rate=0.1,
                    stdev_init=radius / 4, center_init=center)

    for name in ("SNES", "PGPE"):
        finals, secs, per_gen, solves = [], [], [], []
        for seed in range(seeds):
            net = mlp(sizes, seed)
            center = ParameterSpace(net).center()
            torch.manual_seed(seed)
            problem = NEProblem("max", net, network_eval_func=lambda module: cartpole_return(module),
                                eval_dtype=DTYPE, seed=seed)
            searcher = make(name, problem, center)
            t = time.perf_counter()
            first = None
            for g in range(gens):
                searcher.step()
                if first is None and float(searcher.status["best_eval"]) >= HORIZON:
                    first = (g + 1) * pop
            solves += [] if first is None else [first]
            secs.append(time.perf_counter() - t)
            per_gen.append(secs[-1] / gens)
            finals.append(float(searcher.status["best_eval"]))
        print(f"| {name} (EvoTorch {evotorch.__version__}, NEProblem) | {mean_std(finals)} | "
              f"{solve_cells(solves, seeds)} | {pop * gens} | "
              f"{mean_std(per_gen, '.2g')} | {mean_std(secs, '.2g')} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--part", choices=("supervised", "rollout", "both"), default="both")
    ap.add_argument("--pop", type=int, default=30)
    ap.add_argument("--gens", type=int, default=200, help="supervised generations")
    ap.add_argument("--rollout-gens", type=int, default=30)
    ap.add_argument("--box-radius", type=float, default=2.0)
    args = ap.parse_args()
    start = time.perf_counter()
    if args.part in ("supervised", "both"):
        for hidden in ((16,), (16, 16)):
            supervised(args.seeds, args.pop, args.gens, hidden, args.box_radius)
    if args.part in ("rollout", "both"):
        rollout(args.seeds, args.pop, args.rollout_gens, args.box_radius / 2)
    print(f"\n(total {time.perf_counter() - start:.0f} s, torch {torch.__version__}, "
          f"{torch.get_num_threads()} thread(s))")


if __name__ == "__main__":
    main()
