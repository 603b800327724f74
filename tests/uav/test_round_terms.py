"""Each path is evaluated once an evaluation round: the first round's candidates once for their
scores alone and against the representatives, later the candidates and the representatives in one
batch; the planner's history when it is read; each with the bits of evaluating it anew."""

import itertools

import pytest
import torch

import torchiso.uav.problem as problem_module
from torchiso.uav import PlanningProblem, Scenario
from torchiso.uav.planner import Planner


class Counted:
    """``path_terms`` of the problem module, counting its calls by the shape of the batch."""

    def __init__(self, monkeypatch):
        self.population = self.fleet = 0
        inner = problem_module.path_terms

        def counted(paths, *args, **kwargs):
            if kwargs.get("uav_dim", -1) == -2:
                self.population += 1
            else:
                self.fleet += 1
            return inner(paths, *args, **kwargs)

        monkeypatch.setattr(problem_module, "path_terms", counted)


def _population(pr, shape, seed):
    """Random candidates ``(*runs, U, N, D)`` for ``shape = (*runs, N)``."""
    lo, hi = pr.bounds()
    g = torch.Generator().manual_seed(seed)
    u = torch.rand((*shape[:-1], pr.n_uavs, shape[-1], lo.shape[-1]), generator=g, dtype=pr.dtype)
    return lo[:, None] + (hi - lo)[:, None] * u


@pytest.mark.parametrize("case", [1, 2, 3])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_representatives_breakdown_is_the_breakdown_bit_for_bit(case, dtype):
    pr = PlanningProblem(Scenario.paper_case(case), dtype=dtype)
    reps = _population(pr, (4, 1), seed=case)[..., 0, :]  # (4 runs, U, D)
    got, want = pr.representatives_breakdown(reps), pr.breakdown(reps)
    assert got._fields == want._fields
    for name, a, b in zip(got._fields, got, want, strict=True):
        assert torch.equal(a, b), name


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_a_paths_terms_do_not_depend_on_its_place_in_the_batch(dtype):
    pr = PlanningProblem(Scenario.paper_case(3), dtype=dtype)
    x = _population(pr, (2, 61), seed=5)  # (2 runs, U, 61, D): the sparse eq. (1) route
    whole = pr.population_terms(x)
    # (with torch.atan2 for eq. 6's angles, 4 of these comparisons differed in float32)
    for lo, hi in [(0, 1), (3, 20), (60, 61), (5, 61), (0, 60), (1, 2), (2, 9), (10, 45), (30, 61)]:
        part = pr.population_terms(x[..., lo:hi, :].contiguous())
        for name, a, b in zip(whole._fields, whole, part, strict=True):
            assert torch.equal(a[..., lo:hi], b), (name, lo, hi)
    for i in range(0, 61, 6):  # a fleet of representatives, evaluated alone
        alone = pr.representative_terms(x[..., i, :].contiguous())
        for name, a, b in zip(whole._fields, whole, alone, strict=True):
            assert torch.equal(a[..., i], b), (name, i)


def test_a_round_evaluates_each_path_once(monkeypatch):
    pr = PlanningProblem(Scenario.paper_case(3))
    fresh = PlanningProblem(pr.scenario)  # no caches: every call evaluates anew
    x, y = _population(pr, (2, 9), seed=1), _population(pr, (2, 9), seed=2)  # (2 runs, U, 9, D)
    reps, best = x[..., 3, :].clone(), x[..., 5, :].clone()
    calls = Counted(monkeypatch)
    alone, _ = pr.fitness(x, None)
    f, f_reps = pr.fitness(x, reps)  # the candidates' terms of the first call
    first = (calls.population, calls.fleet)
    # the history of the round's best, then the next round against it: the best once
    cost = pr.representatives_breakdown(best)
    g, g_best = pr.fitness(y, best)
    second = (calls.population, calls.fleet)
    # the same values in a new tensor (no part improved): the same terms, not evaluated again
    h_best = pr.fitness(y, best.clone())[1]
    third = (calls.population, calls.fleet)
    assert (first, second, third) == ((1, 1), (2, 2), (3, 2))
    assert torch.equal(alone, fresh.single_costs(x))
    assert torch.equal(f, fresh.fleet_fitness(x, reps))
    assert torch.equal(f_reps, fresh.representatives_fitness(fresh.representative_terms(reps)))
    assert torch.equal(cost.total, fresh.breakdown(best).total)
    assert torch.equal(g, fresh.fleet_fitness(y, best))
    assert torch.equal(h_best, g_best)


def test_a_round_looks_its_representatives_up_by_value_once(monkeypatch):
    """Where the representatives are evaluated apart from the candidates (a GPU, the fused
    kernel), a round compares them by value with the kept ones once: on a GPU each comparison
    waits for the device."""
    pr = PlanningProblem(Scenario.paper_case(3))
    pr.fused = True  # the route that does not join the representatives to the candidates' batch
    fresh = PlanningProblem(pr.scenario)
    fresh.fused = True
    x = _population(pr, (9,), seed=5)
    pr.fitness(x, None)
    pr.fitness(x, x[..., 0, :].clone())
    compared = []
    inner = torch.equal
    monkeypatch.setattr(problem_module.torch, "equal", lambda a, b: compared.append(1) or inner(a, b))
    reps = x[..., 1, :].clone()  # a part improved: new values
    f, f_reps = pr.fitness(x.clone(), reps)
    assert len(compared) == 1
    monkeypatch.undo()
    assert torch.equal(f, fresh.fleet_fitness(x, reps))
    assert torch.equal(f_reps, fresh.representatives_fitness(fresh.representative_terms(reps)))


def test_what_changed_in_place_is_evaluated_anew(monkeypatch):
    pr = PlanningProblem(Scenario.paper_case(3))
    fresh = PlanningProblem(pr.scenario)
    x = _population(pr, (7,), seed=3)
    reps = x[..., 0, :].clone()
    pr.fitness(x, None)
    x[..., 1, :] = x[..., 2, :]  # the candidates moved after their first-round call
    assert torch.equal(pr.fitness(x, reps)[0], fresh.fleet_fitness(x, reps))
    reps[..., 0, 0] += 1.0  # the representatives moved in place
    assert torch.equal(pr.fitness(x, reps)[1],
                       fresh.representatives_fitness(fresh.representative_terms(reps)))
    # chunks of one round, each a fresh view: each chunk's terms kept for its second call
    y = _population(pr, (10,), seed=4)
    calls = Counted(monkeypatch)
    for c in (y[..., :5, :], y[..., 5:, :]):
        pr.fitness(c, None)
    parts = [pr.fitness(c, reps)[0] for c in (y[..., :5, :], y[..., 5:, :])]
    assert calls.population == 2
    assert torch.equal(torch.cat(parts, -1), torch.cat(
        [fresh.fleet_fitness(c, reps) for c in (y[..., :5, :], y[..., 5:, :])], -1))


def test_a_generation_makes_one_evaluation_and_the_history_one_when_read(monkeypatch):
    calls = Counted(monkeypatch)
    p = Planner(Scenario.paper_case(3), "gwo", 12, 4, seed=0)
    seen, best = [], []
    p.register_generation_hook(lambda q: (seen.append((calls.population, calls.fleet)),
                                          best.append(q.best_x.clone())))
    result = p.run()
    # the first round: the candidates alone, then the best-alone partners; after it one call a
    # generation, the candidates and the representatives in one batch
    assert seen[0] == (1, 1)
    for (pop0, fleet0), (pop1, fleet1) in itertools.pairwise(seen):
        assert (pop1 - pop0, fleet1 - fleet0) == (1, 0)
    # the four generations' history, read at the end: their representatives in one call
    assert (calls.population, calls.fleet) == (4, 2)
    # each row is the breakdown of that generation's representatives, evaluated alone
    fresh = PlanningProblem(p.scenario)
    for g, row in enumerate(result.history):
        assert torch.equal(row, fresh.breakdown(best[g]).total)
        assert torch.equal(result.uav_history[g], fresh.breakdown(best[g]).single)
    # a hook that reads the cost each generation gets the same history, bit for bit
    q = Planner(Scenario.paper_case(3), "gwo", 12, 4, seed=0)
    costs = []
    q.register_generation_hook(lambda r: costs.append(r.cost.total.clone()))
    again = q.run()
    assert torch.equal(again.history, result.history)
    assert torch.equal(torch.stack(costs), result.history)
    assert torch.equal(again.best_x, result.best_x)


def test_the_generations_kept_for_the_history_fill_one_evaluation_at_most(monkeypatch):
    # case 3's six UAVs: 682 generations below the fused kernel's 4096 paths; 700 runs: one
    assert Planner(Scenario.paper_case(3), "gwo", 4, 2, seed=0)._history_batch() == 682
    assert Planner(Scenario.paper_case(3), "gwo", 2, 2, runs=700, seed=0)._history_batch() == 1
    result = Planner(Scenario.paper_case(3), "gwo", 12, 7, seed=0).run()
    monkeypatch.setattr(Planner, "_history_batch", lambda self: 3)
    p, kept = Planner(Scenario.paper_case(3), "gwo", 12, 7, seed=0), []
    p.register_generation_hook(lambda q: kept.append(len(q._pending)))
    again = p.run()
    assert kept == [1, 2, 0, 1, 2, 0, 1]  # evaluated as the third generation is kept
    assert torch.equal(again.history, result.history)
    assert torch.equal(again.uav_history, result.uav_history)


def test_the_history_is_each_generations_breakdown_on_the_test_device(device):
    # on the CPU the generations are evaluated together, elsewhere one by one: either way each
    # row is that generation's representatives evaluated alone, whether or not a hook reads it
    scenario = Scenario.paper_case(2)

    def planner():
        return Planner(PlanningProblem(scenario, device=device), "pso", 10, 5, runs=2, seed=3)

    p, best = planner(), []
    p.register_generation_hook(lambda q: best.append(q.best_x.clone()))
    result = p.run()
    fresh = PlanningProblem(scenario, device=device)
    for g, row in enumerate(result.history):
        assert torch.equal(row.cpu(), fresh.breakdown(best[g]).total.cpu()), g
    q, costs = planner(), []
    q.register_generation_hook(lambda r: costs.append(r.cost.total.clone()))
    again = q.run()
    assert torch.equal(again.history, result.history)
    assert torch.equal(torch.stack(costs).cpu(), result.history.cpu())
    assert torch.equal(again.best_x, result.best_x)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_a_round_in_inference_mode_gives_normal_tensors_of_the_same_bits(dtype):
    pr = PlanningProblem(Scenario.paper_case(3), dtype=dtype)  # caches empty: the round fills them
    x = _population(pr, (2, 9), seed=4)
    reps = x[..., 2, :].clone()
    alone, none = pr.fitness(x, None)
    f, f_reps = pr.fitness(x, reps)
    cost = pr.representatives_breakdown(reps)
    assert none is None
    for t in (alone, f, f_reps, *cost):
        assert not t.is_inference()
    # the same numbers as the calls outside a round, which autograd could run through
    fresh = PlanningProblem(pr.scenario, dtype=dtype)
    assert torch.equal(alone, fresh.single_costs(x))
    assert torch.equal(f, fresh.fleet_fitness(x, reps))
    assert torch.equal(f_reps, fresh.representatives_fitness(fresh.representative_terms(reps)))
    for a, b in zip(cost, fresh.breakdown(reps), strict=True):
        assert torch.equal(a, b)
    f.add_(1.0)  # the optimizer's state may be edited in place


def test_the_planner_hands_out_normal_tensors_of_what_it_keeps_as_the_round_made_it():
    planner = Planner(Scenario.paper_case(3), "gwo", 8, 3, seed=0)
    planner.run()
    kept = planner.problem.representatives_breakdown(planner.best_x, copy=False)
    assert all(t.is_inference() for t in kept)  # what the planner keeps a generation, uncopied
    for t in (*planner.cost, planner.history, planner.uav_history, *planner.contributions().values()):
        assert not t.is_inference()
    state = planner.state_dict()
    assert not any(t.is_inference() for t in (*state["history"], *state["last"].values()))
    for a, b in zip(planner.cost, planner.problem.breakdown(planner.best_x), strict=True):
        assert torch.equal(a, b)
    planner.cost.total.add_(0.0)  # a user may edit what is handed out


def test_caches_filled_in_a_round_serve_gradients_afterwards():
    pr = PlanningProblem(Scenario.paper_case(3))
    x = _population(pr, (1, 5), seed=5)
    pr.fitness(x, None)  # the encoding's geometry and endpoints are built inside inference mode
    assert pr.encoding._cache and not any(
        t.is_inference() for v in pr.encoding._cache.values() if isinstance(v, tuple)
        for t in v if isinstance(t, torch.Tensor))
    reps = x[..., 0, :].clone().requires_grad_()
    pr.objective(reps, smooth=True).sum().backward()
    assert reps.grad is not None and torch.isfinite(reps.grad).all()
    # a round through which autograd runs is not in inference mode
    cand = x.clone().requires_grad_()
    f, _ = pr.fitness(cand, reps.detach())
    f.sum().backward()
    assert cand.grad is not None
