"""The fused CPU kernel of the path terms against the torch formulation it stands in for: the same
terms to float rounding on random fleets and planned ones, over eqs. (1)-(3) and an elevation grid;
a path's value independent of the batch around it (bit for bit); torch wherever the kernel must
not run (gradients, the smooth cost, small batches, the switch off, numba missing); the declared
zones and the decoding in the kernel too."""

import dataclasses

import numpy as np
import pytest
import torch

pytest.importorskip("numba")

from torchiso.uav import PlanningProblem, Scenario, fused  # noqa: E402
from torchiso.uav.cost import path_terms  # noqa: E402
from torchiso.uav.fused import kernels  # noqa: E402
from torchiso.uav.ground.analytic import Peak  # noqa: E402
from torchiso.uav.ground.elevation import RasterTerrain  # noqa: E402
from torchiso.uav.ground.grid import ElevationGrid  # noqa: E402
from torchiso.uav.planner import plan  # noqa: E402
from torchiso.uav.zones import CircleZone, PolygonZone  # noqa: E402

DTYPES = (torch.float32, torch.float64)
#: The worst error of a term over a batch, relative to the batch's largest value of that term: a
#: few ulps of the operands (the threat and the collision depth are sums of differences, whose
#: small values carry the rounding of their large operands). Torch's own float32 bits follow the
#: CPU's vector code: measured worst 2.0e-6 with AVX-512, 2.8e-6 with ATEN_CPU_CAPABILITY=default.
WORST = {torch.float32: 1e-5, torch.float64: 1e-13}
#: Per path, relative, for the terms without cancellation (lengths, angles, heights, windows).
PER_PATH = {torch.float32: 5e-6, torch.float64: 2e-14}
SMOOTH_TERMS = ("fuel", "angle", "height", "length", "t_early", "t_late")


def _grid_case() -> Scenario:
    """Case 3 over an elevation grid sampled from its own terrain, lowered so that the starts clear
    it."""
    sc = Scenario.paper_case(3)
    x_m, y_m, _ = sc.space
    step = 250.0
    xs = np.arange(-500.0, x_m + 500.0, step)
    ys = np.arange(-500.0, y_m + 500.0, step)
    gx, gy = np.meshgrid(xs, ys[::-1])
    h = sc.terrain.height(torch.tensor(gx), torch.tensor(gy)).numpy() - sc.clearance_m - 5.0
    grid = ElevationGrid.regular(h, xs[0] - step / 2, ys[0] - step / 2, step, step)
    return dataclasses.replace(sc, terrain=RasterTerrain(grid))


def _anisotropic_case() -> Scenario:
    """Case 3 with peaks wider along x than along y: the cones then stand apart from eq. (2)'s
    bound (the kernel's branch of separate cones and peaks)."""
    sc = Scenario.paper_case(3)
    peaks = tuple(Peak(p.height, p.center, (1.3 * p.slope_km[0], 0.8 * p.slope_km[1]))
                  for p in sc.terrain.peaks)
    return dataclasses.replace(sc, terrain=dataclasses.replace(sc.terrain, peaks=peaks))


CASES = {"analytic": lambda: Scenario.paper_case(3), "grid": lambda: _grid_case(),
         "anisotropic": _anisotropic_case}


def _random(problem: PlanningProblem, n: int, seed: int) -> torch.Tensor:
    lo, hi = problem.bounds()
    g = torch.Generator().manual_seed(seed)
    u = problem.n_uavs
    return lo[:, None] + (hi - lo)[:, None] * torch.rand((1, u, n, lo.shape[-1]), generator=g,
                                                        dtype=lo.dtype)


def _planned(problem: PlanningProblem, scenario: Scenario, n: int, seed: int) -> torch.Tensor:
    """A converged swarm: a short GWO plan's best fleet with small perturbations."""
    best = plan(scenario, "gwo", pop_size=20, iters=15, seed=seed, dtype=problem.params.safe_alt.dtype).best_x
    lo, hi = problem.bounds()
    g = torch.Generator().manual_seed(seed)
    noise = torch.randn((1, problem.n_uavs, n, lo.shape[-1]), generator=g, dtype=lo.dtype)
    x = best.reshape(1, problem.n_uavs, 1, -1) + 0.02 * (hi - lo)[:, None] * noise
    return torch.minimum(torch.maximum(x, lo[:, None]), hi[:, None])


def _compare(a, b, dtype) -> None:
    for name in a._fields:
        ra, rb = getattr(a, name), getattr(b, name)
        if name == "single":
            continue
        scale = rb.abs().max().clamp(min=torch.finfo(dtype).tiny)
        worst = ((ra - rb).abs().max() / scale).item()
        assert worst <= WORST[dtype], (name, worst)
        if name in SMOOTH_TERMS:
            rel = ((ra - rb).abs() / rb.abs().clamp(min=torch.finfo(dtype).tiny)).max().item()
            assert rel <= PER_PATH[dtype], (name, rel)
    # the collision penalty is a step at depth 0: where the two disagree on its side, both depths
    # are within rounding of 0, and elsewhere the single costs agree to rounding
    flip = (a.collision > 0) != (b.collision > 0)
    assert (a.collision[flip].abs().max(initial=0.0) if flip.any() else 0.0) <= 1e-3
    assert (b.collision[flip].abs().max(initial=0.0) if flip.any() else 0.0) <= 1e-3
    same = ~flip
    rel = ((a.single - b.single)[same].abs() / b.single[same].abs()).max().item()
    assert rel <= 10 * PER_PATH[dtype], rel


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("case", ["analytic", "grid", "anisotropic"])
def test_fused_terms_agree_with_torch_on_random_and_planned_fleets(dtype, case):
    sc = CASES[case]()
    problem = PlanningProblem(sc, dtype=dtype)
    fleets = [_random(problem, 700, 1)]
    if case != "grid":
        fleets.append(_planned(problem, sc, 700, 2))
    for x in fleets:
        paths, ground = problem._decoded(x, population=True)
        for g in (ground, None):
            before = fused.routes["fused"]
            a = path_terms(paths, problem.params, problem.surface, uav_dim=-2, ground=g, fused=True)
            assert fused.routes["fused"] == before + 1
            b = path_terms(paths, problem.params, problem.surface, uav_dim=-2, ground=g, fused=False)
            _compare(a, b, dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_fleet_fitness_agrees_with_torch(dtype, monkeypatch):
    sc = Scenario.paper_case(3)
    problem = PlanningProblem(sc, dtype=dtype)
    x = _random(problem, 800, 3)
    reps = x[:, :, 0]
    monkeypatch.setenv(fused.ENV, "0")
    want = problem.fleet_fitness(x, reps)
    monkeypatch.setenv(fused.ENV, "1")
    before = fused.routes["fused"]
    got = problem.fleet_fitness(x, reps)
    assert fused.routes["fused"] > before
    rel = ((got - want).abs() / want.abs()).sort().values
    # a few paths may cross the collision step by rounding (see _compare); the rest agree
    assert rel[: int(0.999 * rel.numel())].max().item() <= 10 * PER_PATH[dtype]


@pytest.mark.parametrize("case", ["analytic", "anisotropic"])
def test_a_paths_value_does_not_depend_on_the_batch_around_it(case):
    # a converged swarm beside random paths: the blocks of the one skip most cones, segment by
    # segment, those of the other few, and a shuffle mixes them; no path's bits may change
    sc = CASES[case]()
    problem = PlanningProblem(sc, dtype=torch.float32)
    x = torch.cat([_random(problem, 150, 4), _planned(problem, sc, 150, 6)], dim=2)  # 28 blocks + 1
    paths, ground = problem._decoded(x, population=True)
    flat, gflat = paths.reshape(-1, *paths.shape[-2:]), ground.reshape(-1, ground.shape[-1])

    def terms(p, g):
        # every path scored as UAV 0's, so that any subset is a batch of that UAV
        return path_terms(p, problem.params, problem.surface, uav=0, ground=g, fused=True)

    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        full = terms(flat, gflat)
        perm = torch.randperm(flat.shape[0], generator=torch.Generator().manual_seed(5))
        shuffled = terms(flat[perm], gflat[perm])
        torch.set_num_threads(1)
        one_thread = terms(flat, gflat)
    finally:
        torch.set_num_threads(threads)
    parts = [terms(p, g) for p, g in zip(flat.tensor_split(3), gflat.tensor_split(3), strict=True)]
    for name in full._fields:
        f = getattr(full, name)
        assert torch.equal(getattr(shuffled, name), f[perm]), name
        assert torch.equal(getattr(one_thread, name), f), name
        assert torch.equal(torch.cat([getattr(p, name) for p in parts]), f), name


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_a_cone_judged_out_of_reach_of_a_box_reaches_no_point_of_it(dtype):
    """``_far_cone`` against the threat of eq. (10) in exact arithmetic at points of the box: at
    its nearest point to the axis, at its corners and inside, from its lowest height up. A cone
    judged out of reach has ``t <= 0`` or lies below every point there; and the test is not
    vacuous: some boxes are judged out of reach, and most that are not are reached."""
    rng = np.random.default_rng(7)
    t = dtype
    zero, d_min, cot = t(0.0), t(1000.0), t(114.58865012930961)
    far = reached = near = 0
    for _ in range(3000):
        x0, y0 = rng.uniform(0, 1e5, 2)
        w, hgt = rng.exponential(8e3, 2)
        box = tuple(t(v) for v in (x0, x0 + w, y0, y0 + hgt, rng.uniform(0, 500)))
        h = t(rng.uniform(50, 400))
        cx, cy = t(x0 + rng.uniform(-2e4, 2e4 + w)), t(y0 + rng.uniform(-2e4, 2e4 + hgt))
        px = np.concatenate([[min(max(float(cx), box[0]), box[1])], [box[0], box[1]],
                             rng.uniform(box[0], box[1], 30)])
        py = np.concatenate([[min(max(float(cy), box[2]), box[3])], [box[2], box[3]],
                             rng.uniform(box[2], box[3], 30)])
        pz = np.concatenate([[box[4]] * 3, rng.uniform(box[4], 600, 30)])
        dist = np.hypot(px - float(cx), py - float(cy))
        reach = float(d_min) - dist + float(cot) * (float(h) - pz)  # eq. (10)'s t, exact
        adds = (reach > 0) & (pz < float(h))
        if kernels._far_cone(box, h, cx, cy, d_min, cot, zero):
            far += 1
            assert not adds.any(), (box, h, cx, cy)
        else:
            near += 1
            reached += bool(adds.any())
    assert far > 300 and near > 300
    assert reached > 0.9 * near


@pytest.mark.parametrize("kind", ["no_fly", "threat"])
def test_zones_judged_out_of_reach_of_a_box_reach_no_point_of_it(kind):
    """``_zones_reach`` against ``ZoneSet.horizontal_depth`` (float64; the limits only lower a
    depth) at points of the box: its corners, the points nearest the circles' centres, and inside.
    Where the zones are judged out of reach, ``depth + plus <= 0`` at all of them; and some boxes
    are judged so, and most of the others are reached."""
    from torchiso.uav.zones import ZoneSet

    zones = ZoneSet([z for z in _zoned(Scenario.paper_case(3)).zones if z.kind == kind],
                    dtype=torch.float64)
    arrays = zones.kernel_arrays()
    boxes = np.empty((arrays[1].shape[0], 4))
    kernels._polygon_boxes(arrays, boxes)
    plus = 1000.0 if kind == "no_fly" else 0.0
    centres = [z.center_m for z in zones.circles]
    rng = np.random.default_rng(8)
    out = reached = inside = 0
    for _ in range(1500):
        x0, y0 = rng.uniform(0, 1e5, 2)
        w, hgt = rng.exponential(5e3, 2)
        box = (x0, x0 + w, y0, y0 + hgt, 0.0)
        px = [box[0], box[1], box[0], box[1], *rng.uniform(box[0], box[1], 40)]
        py = [box[2], box[2], box[3], box[3], *rng.uniform(box[2], box[3], 40)]
        for cx, cy in centres:
            px.append(min(max(cx, box[0]), box[1]))
            py.append(min(max(cy, box[2]), box[3]))
        depth = zones.horizontal_depth(torch.tensor(np.stack([px, py], -1))).amax(-1) + plus
        if kernels._zones_reach(box, arrays, boxes, plus, 0.0):
            inside += 1
            reached += bool((depth > 0).any())
        else:
            out += 1
            assert (depth <= 0).all(), box
    assert out > 200 and inside > 200
    assert reached > 0.5 * inside  # a polygon's box is looser than the polygon


def test_torch_runs_where_the_kernel_must_not(monkeypatch):
    sc = Scenario.paper_case(3)
    problem = PlanningProblem(sc, dtype=torch.float64)
    x = _random(problem, 1000, 6)
    paths, ground = problem._decoded(x, population=True)

    def route(**kw):
        p = kw.pop("paths", paths)
        before = dict(fused.routes)
        path_terms(p, problem.params, problem.surface, uav_dim=-2, ground=kw.pop("ground", ground), **kw)
        return "fused" if fused.routes["fused"] > before.get("fused", 0) else "torch"

    monkeypatch.delenv(fused.ENV, raising=False)
    assert route() == "fused"  # 6000 paths, above the threshold
    assert route(paths=paths[:, :, :10], ground=ground[:, :, :10]) == "torch"  # 60 paths
    assert route(smooth=True) == "torch"
    assert route(fused=False) == "torch"
    leaf = paths.clone().requires_grad_(True)
    assert route(paths=leaf, ground=None) == "torch"
    monkeypatch.setenv(fused.ENV, "0")
    assert route() == "torch"
    assert route(fused=True) == "fused"  # the argument wins
    monkeypatch.setenv(fused.ENV, "1")
    assert route(paths=paths[:, :, :10], ground=ground[:, :, :10]) == "fused"
    monkeypatch.setitem(fused._state, "numba", False)
    assert route() == "torch"
    monkeypatch.setenv(fused.ENV, "yes")
    with pytest.raises(ValueError, match="TORCHISO_FUSED: must be 0, 1 or auto, got 'yes'"):
        route()


def _zoned(sc: Scenario) -> Scenario:
    """``sc`` with no-fly zones and threat sites across the fleet's paths: circles and polygons
    (one with a hole), unbounded, between limits above sea level and between limits above the
    ground."""
    square = ((30_000.0, 30_000.0), (60_000.0, 30_000.0), (60_000.0, 60_000.0), (30_000.0, 60_000.0))
    hole = ((40_000.0, 40_000.0), (40_000.0, 50_000.0), (50_000.0, 50_000.0), (50_000.0, 40_000.0))
    zones = (
        CircleZone(center_m=(50_000.0, 50_000.0), radius_m=6_000.0, kind="no_fly"),
        CircleZone(center_m=(20_000.0, 60_000.0), radius_m=8_000.0, kind="no_fly", floor_m=100.0,
                   ceiling_m=400.0),
        PolygonZone(rings_m=(square, hole), kind="no_fly", ceiling_m=150.0, altitude_ref="agl"),
        CircleZone(center_m=(70_000.0, 30_000.0), radius_m=9_000.0, kind="threat"),
        PolygonZone(rings_m=(((60_000.0, 60_000.0), (85_000.0, 55_000.0), (75_000.0, 85_000.0)),),
                    kind="threat", floor_m=50.0, altitude_ref="agl"),
    )
    return dataclasses.replace(sc, zones=zones)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("case", ["analytic", "grid"])
def test_declared_zones_agree_with_torch(dtype, case):
    sc = _zoned(Scenario.paper_case(3) if case == "analytic" else _grid_case())
    problem = PlanningProblem(sc, dtype=dtype)
    assert problem.params.no_fly is not None and problem.params.threat_zones is not None
    x = _random(problem, 700, 7)
    paths, ground = problem._decoded(x, population=True)
    before = fused.routes["fused"]
    a = path_terms(paths, problem.params, problem.surface, uav_dim=-2, ground=ground, fused=True)
    assert fused.routes["fused"] == before + 1
    b = path_terms(paths, problem.params, problem.surface, uav_dim=-2, ground=ground, fused=False)
    # the zones count: most random paths cross one, and the no-fly penalty applies
    assert (b.no_fly > 0).float().mean() > 0.5 and (b.threat > 0).float().mean() > 0.5
    _compare(a, b, dtype)
    flip = (a.no_fly > 0) != (b.no_fly > 0)
    assert flip.sum() <= 2
    same = ~((a.collision > 0) != (b.collision > 0)) & ~flip
    rel = ((a.single - b.single)[same].abs() / b.single[same].abs()).max().item()
    assert rel <= 10 * PER_PATH[dtype], rel


def test_torch_runs_under_torch_func():
    sc = Scenario.paper_case(3)
    problem = PlanningProblem(sc, dtype=torch.float64)
    x = _random(problem, 10, 7)
    paths = problem._decoded(x, population=True)[0]
    before = fused.routes["fused"]

    def total(p):
        return path_terms(p, problem.params, problem.surface, uav_dim=-2, fused=True).single.sum()

    grad = torch.func.grad(total)(paths)
    assert torch.isfinite(grad).all()
    assert fused.routes["fused"] == before


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("case", ["analytic", "grid"])
def test_the_grounds_heights_agree_with_torch(dtype, case):
    sc = Scenario.paper_case(3) if case == "analytic" else _grid_case()
    surface = sc.terrain.surface("cpu", dtype)
    g = torch.Generator().manual_seed(8)
    x_m = torch.rand(50_000, generator=g, dtype=dtype) * sc.space[0]
    y_m = torch.rand(50_000, generator=g, dtype=dtype) * sc.space[1]
    old = fused.os.environ.get(fused.ENV)
    try:
        fused.os.environ[fused.ENV] = "0"
        want = surface.height(x_m, y_m)
        fused.os.environ[fused.ENV] = "1"
        got = surface.height(x_m, y_m)
    finally:
        fused.os.environ.pop(fused.ENV) if old is None else fused.os.environ.update({fused.ENV: old})
    # eq. (3) to a few ulps of its largest operand (300 m peaks; 2 m ripple in eq. 1)
    worst = ((got - want).abs().max() / want.abs().max()).item()
    assert worst <= WORST[dtype], worst
    x_m.requires_grad_(True)
    assert surface.height(x_m, y_m).requires_grad  # gradients: torch


def test_a_planner_pins_one_route_so_its_chunks_keep_the_bits(monkeypatch):
    monkeypatch.delenv(fused.ENV, raising=False)
    sc = Scenario.paper_case(3)
    problem = PlanningProblem(sc, dtype=torch.float32)
    from torchiso.uav.planner import Planner

    small = Planner(problem, "gwo", pop_size=50, iters=1)
    assert small.problem is problem and problem.fused is None  # 300 paths: torch, call by call
    large = Planner(problem, "gwo", pop_size=800, iters=1)  # 4800 paths a generation
    assert large.problem.fused is True and problem.fused is None
    # chunks of 100 individuals (600 paths, under the size rule's threshold) still take the
    # kernel, so the run is the unchunked run bit for bit
    runs = [plan(sc, algorithm="gwo", pop_size=800, iters=3, seed=1, chunk_size=c) for c in (None, 100)]
    assert torch.equal(runs[0].best_x, runs[1].best_x)
    assert torch.equal(runs[0].history, runs[1].history)
    with fused.pinned(False):
        assert not fused.wanted(10**6)
    with fused.pinned(True):
        assert fused.wanted(10)
        assert not fused.wanted(10, fused=False)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("case", ["analytic", "grid", "absolute"])
def test_the_decoding_kernel_gives_the_bits_of_the_torch_decoding(dtype, case):
    from torchiso.uav.encoding import PlaneEncoding

    sc = _grid_case() if case == "grid" else Scenario.paper_case(3)
    encoding = PlaneEncoding(sc, altitude="absolute" if case == "absolute" else "agl")
    problem = PlanningProblem(sc, encoding=encoding, dtype=dtype)
    x = _random(problem, 701, seed=11).expand(2, -1, -1, -1).contiguous()  # 8412 rows, odd blocks
    x[1] = x[1].flip(-2)

    def torch_decoding(v, index, extra):
        wp, ground = encoding._waypoints(v, index, extra)
        return encoding._assemble(wp, index, extra), ground

    before = fused.routes["fused"]
    with fused.pinned(True):  # the heights by the height kernels on both sides
        pairs = [
            (encoding.decode_population(x, with_ground=True), torch_decoding(x, slice(None), 1)),
            (encoding.decode(x[:, :, 0], with_ground=True), torch_decoding(x[:, :, 0], slice(None), 0)),
            (encoding.decode(x[:, 4], uav=4, with_ground=True), torch_decoding(x[:, 4], 4, 0)),
        ]
    for (paths, ground), (want_paths, want_ground) in pairs:
        assert torch.equal(paths, want_paths)
        assert (ground is None) == (want_ground is None) == (case == "absolute")
        if ground is not None:
            assert torch.equal(ground, want_ground)
    assert fused.routes["fused"] == before  # the decoding is not an evaluation
    x.requires_grad_(True)  # gradients: the torch decoding, differentiable
    assert encoding.decode_population(x).requires_grad
