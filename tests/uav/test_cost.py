"""Cost terms, eqs. (4)-(12): hand-computed values, invariants, co-evolution fitness."""

import dataclasses
import math
from pathlib import Path

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from torchiso.core.box import Box
from torchiso.uav import PlanningProblem, Scenario
from torchiso.uav import cost as C
from torchiso.uav.ground import Peak, Terrain
from torchiso.uav.scenario import UAV

FLAT = Terrain(a=0.0, b=0.0, c=0.0, d=0.0, e=0.0, f=0.0, g=0.0, peaks=())  # z = max(sin(y_km), 0)


def straight(sc: Scenario, dtype=torch.float64, z=None, device=None) -> torch.Tensor:
    """Straight S -> E paths ``(U, n+2, 3)``; with ``z`` the interior points are at altitude z."""
    s = torch.tensor([u.start for u in sc.uavs], dtype=dtype, device=device)
    e = torch.tensor([u.target for u in sc.uavs], dtype=dtype, device=device)
    t = torch.linspace(0, 1, sc.n_points, dtype=dtype, device=device)[:, None]
    p = s[:, None] + t * (e - s)[:, None]
    if z is not None:
        p[:, 1:-1, 2] = z
    return p


def problem(sc: Scenario, dtype=torch.float64, device=None, encoding=None) -> PlanningProblem:
    """The scenario evaluated on ``device``/``dtype`` (the paths' device and dtype)."""
    return PlanningProblem(sc, encoding=encoding, dtype=dtype, device=device)


def test_fuel_of_known_polyline():
    p = torch.tensor([[0.0, 0, 0], [3, 4, 0], [3, 4, 12], [3, 4, 12]], dtype=torch.float64)
    assert C.fuel_cost(p).item() == pytest.approx(17.0)
    assert C.segment_lengths(p).tolist() == pytest.approx([5.0, 12.0, 0.0])


def test_angles_by_hand():
    p = torch.tensor([[0.0, 0, 0], [100, 0, 100], [200, 0, 100], [200, 0, 0]], dtype=torch.float64)
    assert C.climb_angles(p).tolist() == pytest.approx([math.pi / 4, 0.0, math.pi / 2])
    level = torch.tensor([[0.0, 0, 50], [1e4, 2e3, 50], [3e4, 1e3, 50]])
    assert C.angle_cost(level).item() == 0.0
    glide = torch.tensor([[0.0, 0, 100], [100 * math.sqrt(3), 0, 0]], dtype=torch.float64)
    assert C.angle_cost(glide).item() == pytest.approx(math.pi / 6)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_a_climb_angle_does_not_depend_on_its_place_in_the_batch(dtype):
    g = torch.Generator().manual_seed(0)
    paths = torch.rand(7, 53, 12, 3, generator=g, dtype=dtype) * torch.tensor([5e4, 5e4, 3e3], dtype=dtype)
    whole = C.climb_angles(paths)
    flat = paths.reshape(-1, 12, 3)
    # every start and length of a slice: the ends of a CPU kernel's vector loop fall on each path
    for lo, hi in [(0, 1), (0, 5), (3, 7), (100, 371), (370, 371), (17, 371), (1, 2)]:
        assert torch.equal(C.climb_angles(flat[lo:hi].clone()), whole.reshape(-1, 11)[lo:hi])
    # against atan2: within two units in the last place
    d = paths[..., 1:, :] - paths[..., :-1, :]
    ref = torch.atan2(d[..., 2].abs(), torch.hypot(d[..., 0], d[..., 1]))
    assert ((whole - ref).abs() <= 2 * torch.finfo(dtype).eps * ref).all()
    # the ends of the range: a vertical segment, a null one
    p = torch.tensor([[0.0, 0, 0], [0, 0, 5], [0, 0, 5], [1, 0, 5]], dtype=dtype)
    assert C.climb_angles(p).tolist() == [torch.pi / 2 if dtype == torch.float64 else
                                          torch.tensor(torch.pi / 2, dtype=dtype).item(), 0.0, 0.0]


def test_height_by_hand():
    # along y = 0 the flat terrain is 0, so h_i is the altitude; S and E are excluded
    p = torch.tensor([[0.0, 0, 0], [1e3, 0, 120], [2e3, 0, 80], [3e3, 0, 999]], dtype=torch.float64)
    assert C.height_cost(p, FLAT, 100.0).item() == pytest.approx(40.0)
    # above a peak, h_i is measured from the terrain
    hill = Terrain(a=0.0, b=0.0, c=0.0, d=0.0, e=0.0, f=0.0, g=0.0,
                   peaks=(Peak(200.0, (1000.0, 0.0), (5.0, 5.0)),))
    p2 = torch.tensor([[0.0, 0, 0], [1e3, 0, 300], [2e3, 0, 0]], dtype=torch.float64)
    assert C.height_cost(p2, hill, 100.0).item() == pytest.approx(0.0, abs=1e-9)


def test_threat_by_hand(device):
    # one segment from (-1000, d, h) to (1000, d, h), m = 2 samples at x = -500, +500;
    # cone H = 100, tan(theta) = 0.1, d_Tmin = 100: R_T(50) = 500
    peak_h = torch.tensor([100.0], dtype=torch.float64, device=device)
    peak_xy = torch.tensor([[0.0, 0.0]], dtype=torch.float64, device=device)

    def thr(d, h):
        p = torch.tensor([[-1000.0, d, h], [1000.0, d, h]], dtype=torch.float64, device=device)
        return C.threat_cost(p, peak_h, peak_xy, 0.1, 100.0, 2).item()

    assert thr(0.0, 50.0) == pytest.approx(2 * (600.0 - 500.0))
    assert thr(300.0, 50.0) == pytest.approx(2 * (600.0 - math.hypot(500.0, 300.0)))
    assert thr(400.0, 50.0) == 0.0  # d_T = 640 > R_T + d_Tmin
    assert thr(0.0, 100.0) == 0.0  # h >= H(k)
    assert thr(0.0, 150.0) == 0.0
    # sampled points are the centres of m equal sections
    p = torch.tensor([[0.0, 0, 0], [10.0, 0, 0]], dtype=torch.float64)
    assert C.sample_points(p, 5)[0, :, 0].tolist() == pytest.approx([1, 3, 5, 7, 9])


def test_threat_chunking_matches(device):
    g = torch.Generator(device=device).manual_seed(0)
    sc = Scenario.paper_case(3)
    paths = torch.rand(3000, sc.n_points, 3, dtype=torch.float64, generator=g, device=device)
    paths = paths * torch.tensor([1e5, 1e5, 400], dtype=torch.float64, device=device)
    cp = problem(sc, device=device).params
    a = C.threat_cost(paths, cp.peak_h, cp.peak_xy, sc.tan_theta, sc.d_t_min, 10, chunk=128)
    b = C.threat_cost(paths, cp.peak_h, cp.peak_xy, sc.tan_theta, sc.d_t_min, 10, chunk=10**6)
    assert torch.allclose(a, b) and (a > 0).any()


def test_high_path_has_no_threat(device):
    sc = Scenario.paper_case(1)
    pr = problem(sc, device=device)
    br = pr.evaluate(straight(sc, z=450.0, device=device))
    assert br.threat.device.type == device.type
    # only the climb out of S and the descent into E are below the summits, far from peaks
    assert torch.all(br.threat == 0)
    high = straight(sc, device=device)
    high[..., 2] = 400.0  # whole path above the 300 m summit
    cp = pr.params
    assert torch.all(C.threat_cost(high, cp.peak_h, cp.peak_xy, sc.tan_theta, sc.d_t_min, 10) == 0)
    # the ground-level straight line
    assert (pr.evaluate(straight(sc, device=device)).threat > 0).all()


def test_time_windows_and_coop_by_hand():
    lo, hi = C.time_windows(torch.tensor([6000.0, 12000.0]), 40.0, 60.0)
    assert lo.tolist() == [100.0, 200.0] and hi.tolist() == [150.0, 300.0]

    def coop(*lengths):
        c, t_lo, t_hi = C.coop_cost(torch.tensor(lengths, dtype=torch.float64), 40.0, 60.0)
        return c.item(), t_lo.item(), t_hi.item()

    # [100, 150] and [120, 180]: overlap 30 >= T_min / 3 = 50 / 3  -> 0
    assert coop(6000.0, 7200.0) == pytest.approx((0.0, 120.0, 150.0))
    # [100, 150] and [140, 210]: overlap 10 < 50 / 3 -> 1 - 3 * 10 / 50
    assert coop(6000.0, 8400.0)[0] == pytest.approx(0.4)
    # touching and disjoint windows -> 1
    assert coop(6000.0, 9000.0)[0] == 1.0
    assert coop(6000.0, 9600.0)[0] == 1.0
    assert coop(6000.0)[0] == 0.0  # a single UAV is always coordinated
    # continuity at T_min / 3: overlap 50/3 exactly
    assert coop(6000.0, 60.0 * (150.0 - 50.0 / 3.0))[0] == pytest.approx(0.0, abs=1e-12)


def test_paper_table6_windows():
    # Table 6 ranges in km; the windows [L / 60, L / 40] of UAVs 1 and 2 match the table
    lo, hi = C.time_windows(torch.tensor([109736.7, 102511.5, 101285.4], dtype=torch.float64),
                            40.0, 60.0)
    assert lo.tolist() == pytest.approx([1828.9450, 1708.5250, 1688.0900], abs=1e-3)
    assert hi[:2].tolist() == pytest.approx([2743.4175, 2562.7875], abs=1e-3)
    # UAV 3: 101 285.4 / 40 = 2 532.135, not the table's 2 562.133 8
    assert hi[2].item() == pytest.approx(2532.135, abs=1e-3)


def test_straight_line_normalisation(device):
    sc = Scenario.paper_case(1)
    p = straight(sc, device=device)
    pr = problem(sc, device=device)
    terms = pr.path_terms(p)
    cp = pr.params
    # k1 J_fuel = 1 on the straight line
    assert (cp.scale[:, 0] * terms.fuel).tolist() == pytest.approx([1.0] * 3)
    assert cp.scale[:, 2].tolist() == pytest.approx([1 / (10 * 500.0)] * 3)
    widest = 300.0 / math.tan(math.radians(0.5)) + 1000.0
    assert cp.scale[:, 3].tolist() == pytest.approx([1 / (10 * widest)] * 3)
    lxy = math.hypot(99e3, 29e3)
    assert cp.scale[0, 1].item() == pytest.approx(1 / (11 * math.atan(500.0 * 11 / lxy)))
    w = sc.weights
    expected = (w[0] * cp.scale[:, 0] * terms.fuel + w[1] * cp.scale[:, 1] * terms.angle
                + w[2] * cp.scale[:, 2] * terms.height + w[3] * cp.scale[:, 3] * terms.threat
                + C.collision_penalty(terms.collision))
    assert torch.allclose(terms.single, expected)
    br = pr.evaluate(p)
    assert torch.allclose(br.total, br.single.mean(-1) + w[4] * br.coop)


def test_shapes_and_uav_axes(device):
    sc = Scenario.paper_case(2)
    pr = problem(sc, device=device)
    enc = pr.encoding
    lo, hi = enc.bounds(device, dtype=torch.float64)
    x = lo[:, None] + (hi - lo)[:, None] * torch.rand(5, 2, sc.n_uavs, 7, enc.dim,
                                                      dtype=torch.float64, device=device)
    pop = enc.decode_population(x)  # (5, 2, U, 7, P, 3)
    t_pop = pr.path_terms(pop, uav_dim=-2)
    assert t_pop.single.shape == (5, 2, sc.n_uavs, 7)
    fleets = pop.transpose(-3, -4)  # (5, 2, 7, U, P, 3)
    br = pr.evaluate(fleets)
    assert br.fuel.shape == (5, 2, 7, sc.n_uavs) and br.total.shape == (5, 2, 7)
    assert torch.allclose(br.single, t_pop.single.transpose(-1, -2))
    one = pr.path_terms(pop[:, :, 1], uav=1)
    assert torch.allclose(one.single, t_pop.single[:, :, 1])
    with pytest.raises(ValueError, match="paths"):
        pr.evaluate(fleets[..., :5, :])
    with pytest.raises(ValueError, match="UAV axis"):
        pr.evaluate(fleets[..., :2, :, :])


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_dtypes_follow_input(dtype, device):
    sc = Scenario.paper_case(3)
    ref_pr = problem(sc)  # float64 on the CPU
    enc = ref_pr.encoding
    lo, hi = enc.bounds(dtype=torch.float64)
    g = torch.Generator().manual_seed(1)
    x = lo + (hi - lo) * torch.rand((64, sc.n_uavs, enc.dim), generator=g, dtype=torch.float64)
    ref = ref_pr.evaluate(enc.decode(x))
    pr = problem(sc, dtype=dtype, device=device, encoding=enc)
    br = pr.evaluate(enc.decode(x.to(device=device, dtype=dtype)))
    for name in br._fields:
        assert getattr(br, name).dtype == dtype, name
        assert getattr(br, name).device.type == device.type, name
    br = br._replace(**{name: getattr(br, name).cpu() for name in br._fields})
    assert torch.allclose(br.total.double(), ref.total, rtol=1e-4)
    assert torch.allclose(br.threat.double(), ref.threat, rtol=1e-3, atol=1.0)


paths_strategy = st.lists(
    st.tuples(st.floats(0, 1e5), st.floats(0, 1e5), st.floats(0, 500)), min_size=4, max_size=4
)


@settings(max_examples=60, deadline=None)
@given(st.lists(paths_strategy, min_size=2, max_size=2), st.integers(0, 2**31))
def test_invariants(interior, seed):
    sc = Scenario.paper_case(1, n_waypoints=4, samples_per_segment=3)
    fleet = []
    for u, pts in zip(sc.uavs[:2], interior, strict=True):
        fleet.append([list(u.start), *[list(p) for p in pts], list(u.target)])
    fleet.append(straight(sc)[2].tolist())
    p = torch.tensor(fleet, dtype=torch.float64)
    br = problem(sc).evaluate(p)
    for name in ("fuel", "angle", "height", "threat", "single", "coop", "total"):
        assert (getattr(br, name) >= 0).all(), name
    direct = torch.linalg.vector_norm(p[:, -1] - p[:, 0], dim=-1)
    assert (br.fuel >= direct * (1 - 1e-12)).all()
    assert (br.angle <= 5 * math.pi / 2 + 1e-12).all()
    assert 0.0 <= br.coop.item() <= 1.0
    assert br.total.item() >= sc.weights[0]  # k1 J_fuel >= 1 for every UAV


def _brute_force(sc, enc, x, reps):
    pr = problem(sc, dtype=x.dtype, device=x.device, encoding=enc)
    out = torch.empty(x.shape[:-1], dtype=x.dtype)
    for b in range(x.shape[0]):
        for u in range(x.shape[1]):
            for i in range(x.shape[2]):
                fleet = reps[b].clone()
                fleet[u] = x[b, u, i]
                out[b, u, i] = pr.objective(fleet)
    return out


@pytest.mark.parametrize("case", [1, 2])
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_fleet_fitness_equals_brute_force(case, dtype, device):
    sc = Scenario.paper_case(case)
    pr = problem(sc, dtype=dtype, device=device)
    enc = pr.encoding
    lo, hi = enc.bounds(dtype=dtype)
    g = torch.Generator().manual_seed(case)
    x = lo[:, None] + (hi - lo)[:, None] * torch.rand(
        (2, sc.n_uavs, 5, enc.dim), generator=g, dtype=dtype
    )
    reps = lo + (hi - lo) * torch.rand((2, sc.n_uavs, enc.dim), generator=g, dtype=dtype)
    # make some fleets lose their common arrival time
    reps[1, 0, :10] = hi[0, :10]
    fast = pr.fleet_fitness(x.to(device), reps.to(device))
    assert fast.shape == (2, sc.n_uavs, 5) and fast.dtype == dtype
    assert fast.device.type == device.type
    fast = fast.cpu()
    slow = _brute_force(sc, enc, x, reps)  # on the CPU
    tol = 1e-10 if dtype == torch.float64 else 1e-5
    assert torch.allclose(fast, slow, rtol=tol, atol=tol)


@pytest.mark.parametrize("source", ["case3", "jacksboro"])
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_representative_terms_give_the_same_bits(source, dtype, device):
    # the planner evaluates the representatives once a round and reuses their terms
    root = Path(__file__).resolve().parents[2]
    sc = Scenario.paper_case(3) if source == "case3" else Scenario.from_file(root / "examples/jacksboro.toml")
    pr = problem(sc, dtype=dtype, device=device)
    lo, hi = pr.bounds()
    g = torch.Generator().manual_seed(7)
    x = (lo[:, None] + (hi - lo)[:, None] * torch.rand((2, *lo.shape[:1], 9, lo.shape[-1]), generator=g,
                                                       dtype=dtype).to(device))
    reps = lo + (hi - lo) * torch.rand((2, *lo.shape), generator=g, dtype=dtype).to(device)
    terms = pr.representative_terms(reps)
    assert torch.equal(pr.fleet_fitness(x, reps, rep_terms=terms), pr.fleet_fitness(x, reps))
    as_population = pr.fleet_fitness(reps.unsqueeze(-2), reps).squeeze(-1)
    assert torch.equal(pr.representatives_fitness(terms), as_population)


@settings(max_examples=20, deadline=None)
@given(st.integers(1, 4), st.integers(1, 4), st.integers(0, 2**31))
def test_fleet_fitness_property(n_uavs, pop, seed):
    g = torch.Generator().manual_seed(seed)
    starts = [(1000.0, 1000.0 + 20000.0 * u, 0.0) for u in range(n_uavs)]
    targets = [(99000.0, 5000.0 + 20000.0 * u, 70.0) for u in range(n_uavs)]
    sc = Scenario.make(starts, targets, n_waypoints=3, samples_per_segment=2)
    pr = problem(sc)
    enc = pr.encoding
    lo, hi = enc.bounds(dtype=torch.float64)
    x = lo[:, None] + (hi - lo)[:, None] * torch.rand((1, n_uavs, pop, enc.dim), generator=g,
                                                      dtype=torch.float64)
    reps = x[:, :, 0].clone()
    fast = pr.fleet_fitness(x, reps)
    assert torch.allclose(fast, _brute_force(sc, enc, x, reps), rtol=1e-10, atol=1e-12)
    # individual 0 is the representative: every UAV sees the same fleet
    assert torch.allclose(fast[0, :, 0], fast[0, 0, 0].expand(n_uavs))


def test_single_uav_fleet():
    sc = Scenario(uavs=(UAV((1000.0, 1000.0, 0.0), (90000.0, 80000.0, 50.0), 120.0),))
    p = straight(sc)[None]
    br = problem(sc).evaluate(p)
    assert br.coop.item() == 0.0
    assert br.total.item() == pytest.approx(br.single.item())


def test_collision_depth_and_penalty(device):
    # a level path at 100 m straight over the 300 m peak at (50, 45) km
    sc = Scenario.make([(30000.0, 45000.0, 100.0)], [(70000.0, 45000.0, 100.0)], n_waypoints=2)
    p = torch.tensor([[30000.0, 45000.0, 100.0], [43000.0, 45000.0, 100.0],
                      [57000.0, 45000.0, 100.0], [70000.0, 45000.0, 100.0]], dtype=torch.float64,
                     device=device)
    depth = C.collision_cost(p, sc.terrain, 10)
    assert depth.device.type == device.type
    frac = (torch.arange(10, dtype=torch.float64, device=device) + 0.5) / 10
    xs = torch.cat([p[i, 0] + frac * (p[i + 1, 0] - p[i, 0]) for i in range(3)])
    ground = sc.terrain.height(xs, torch.full_like(xs, 45000.0))
    assert depth.item() == pytest.approx((ground - 100.0).clamp(min=0).sum().item(), rel=1e-9)
    assert depth.item() > 100.0
    assert C.collision_penalty(depth).item() == pytest.approx(1.0 + depth.item() / 1000.0)
    high = p.clone()
    high[:, 2] = 400.0
    assert C.collision_cost(high, sc.terrain, 10).item() == 0.0
    assert C.collision_penalty(torch.zeros(())).item() == 0.0


def test_waypoint_on_the_ground_is_a_collision():
    # the samples are section centres: a waypoint sitting on the terrain is caught separately
    sc = Scenario.make([(30000.0, 10000.0, 400.0)], [(70000.0, 10000.0, 400.0)], n_waypoints=1)
    ground = sc.terrain.height(torch.tensor(50000.0, dtype=torch.float64),
                               torch.tensor(10000.0, dtype=torch.float64)).item()
    p = torch.tensor([[[30000.0, 10000.0, 400.0], [50000.0, 10000.0, ground],
                       [70000.0, 10000.0, 400.0]]], dtype=torch.float64)
    pr = problem(sc)
    terms = pr.path_terms(p)
    # the waypoint is clearance_m (default 10 m) too low
    assert sc.clearance_m == pr.params.clearance_m == 10.0
    assert terms.collision.item() == pytest.approx(sc.clearance_m, abs=1e-6)
    # the clearance is the scenario's
    high = Scenario.make([(30000.0, 10000.0, 400.0)], [(70000.0, 10000.0, 400.0)], n_waypoints=1,
                         clearance_m=25.0)
    samples = C.sample_points(p, high.samples_per_segment).reshape(-1, 3)
    ground_s = high.terrain.height(samples[:, 0], samples[:, 1])
    expected = (ground_s + 25.0 - samples[:, 2]).clamp(min=0).sum().item() + 25.0
    assert expected > 25.0  # the samples next to the waypoint are within 25 m of the ground too
    assert problem(high).path_terms(p).collision.item() == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_threat_and_collision_in_one_pass(dtype, device):
    sc = Scenario.paper_case(3)
    enc = problem(sc, dtype=dtype, device=device).encoding
    g = torch.Generator(device=device).manual_seed(4)
    paths = enc.decode_population(Box(*enc.bounds(device, dtype)).uniform(300, g))  # (U, 300, ..)
    both = C.threat_and_collision(paths, sc.terrain, sc.tan_theta, sc.d_t_min, 10, margin=10.0,
                                  chunk=256)
    assert both.shape == (2, sc.n_uavs, 300)
    h, xy, _ = sc.terrain.peak_tensors(device, dtype)
    torch.testing.assert_close(both[0], C.threat_cost(paths, h, xy, sc.tan_theta, sc.d_t_min, 10))
    torch.testing.assert_close(both[1], C.collision_cost(paths, sc.terrain, 10, margin=10.0))
    assert (both[0] > 0).any() and (both[1] > 0).any()  # both terms are exercised
    # the terrain bound to the device (an AnalyticSurface) gives the same terms
    surface = sc.terrain.surface(device, dtype)
    torch.testing.assert_close(
        C.threat_and_collision(paths, surface, sc.tan_theta, sc.d_t_min, 10, margin=10.0,
                               chunk=256), both)
    torch.testing.assert_close(C.collision_cost(paths, surface, 10, margin=10.0), both[1])


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_threat_pass_in_place_has_the_bits_of_the_formula_out_of_place(dtype, device):
    # the pass writes the exponents of eq. (2) and the cones' t into buffers it is done with;
    # the same kernels out of place give the same numbers
    from torchiso.uav.cost.samples import _sample_terms

    sc = Scenario.paper_case(3)
    pp = problem(sc, dtype=dtype, device=device)
    g = torch.Generator(device=device).manual_seed(7)
    paths = pp.decode_population(Box(*pp.bounds()).uniform(200, g)).flatten(0, 1)  # (1200, P, 3)
    cp, surface = pp.params, pp.surface
    frac = (torch.arange(cp.samples, device=device, dtype=dtype) + 0.5) / cp.samples
    cones = (cp.peak_h, cp.peak_xy, cp.cot_theta, cp.d_t_min)
    got = _sample_terms(paths, frac, cones, surface, cp.clearance_m)

    a, d = paths[:, :-1, :], paths[:, 1:, :] - paths[:, :-1, :]
    x, y, z = (torch.addcmul(a[..., i:i + 1], d[..., i:i + 1], frac) for i in range(3))
    col = (-1, 1, 1, 1)
    dx = x.unsqueeze(0) - cp.peak_xy[:, 0].view(col)
    dy = y.unsqueeze(0) - cp.peak_xy[:, 1].view(col)
    below = torch.nn.functional.threshold(cp.peak_h.view(col) - z.unsqueeze(0), 0.0, -math.inf)
    d2 = dx.mul(dx).addcmul(dy, dy)
    e = torch.mul(d2, surface.exponent_scale.view(col)).clamp(min=-80.0).exp()
    z2 = torch.tensordot(surface.peak_h, e, dims=1)
    t = torch.rsub(d2.sqrt(), cp.d_t_min).add(below, alpha=cp.cot_theta).clamp(min=0.0)
    depth = torch.maximum(surface.base(x, y), z2).add(cp.clearance_m).sub(z).relu()
    assert torch.equal(got[0], t.sum((0, 2, 3)))
    assert torch.equal(got[1], depth.sum((1, 2)))
    assert (got[0] > 0).any() and (got[1] > 0).any()  # both terms are exercised


def test_the_weighted_scale_is_each_weight_times_its_column_and_follows_scale():
    pp = problem(Scenario.paper_case(3), dtype=torch.float32)
    cp = pp.params
    w = [cp.terms.weight(row, cp.weights) for row in cp.terms.path]
    by_column = torch.stack([w[i] * cp.scale[:, i] for i in range(len(w))], -1)
    assert torch.equal(cp.weighted_scale(), by_column)  # the products the cost wrote per column
    assert cp.weighted_scale() is cp.weighted_scale()  # kept
    with torch.no_grad():
        cp.scale[0, 0] *= 2.0  # an edit in place is seen
    assert cp.weighted_scale()[0, 0] == w[0] * cp.scale[0, 0]
    scale = cp.scale.clone().requires_grad_()
    learnt = dataclasses.replace(cp, scale=scale)
    learnt.weighted_scale().sum().backward()  # a learnt scale takes its gradient
    assert torch.equal(scale.grad, torch.tensor(w).expand_as(scale))


def test_the_sample_fractions_are_made_once_and_serve_autograd():
    from torchiso.uav.cost.samples import _fractions

    with torch.inference_mode():
        frac = _fractions(7, torch.float64, torch.device("cpu"))  # first made inside a round
    assert not frac.is_inference() and frac is _fractions(7, torch.float64, torch.device("cpu"))
    assert torch.equal(frac, (torch.arange(7, dtype=torch.float64) + 0.5) / 7)
    p = torch.rand(2, 5, 3, dtype=torch.float64, requires_grad=True)
    C.sample_points(p, 7).sum().backward()  # autograd saves them
    assert p.grad is not None
