"""Decision-vector encodings."""

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import torchiso.uav.cost as C
from torchiso.uav import FreeEncoding, PlaneEncoding, PlanningProblem, Scenario


def rand_in(lo, hi, *shape, seed=0):
    g = torch.Generator().manual_seed(seed)
    return lo + (hi - lo) * torch.rand((*shape, *lo.shape), generator=g, dtype=lo.dtype)


@pytest.mark.parametrize("altitude", ["agl", "absolute"])
def test_plane_zero_offsets_lie_on_the_chord(altitude):
    sc = Scenario.paper_case(1)
    enc = PlaneEncoding(sc, altitude=altitude)
    assert enc.dim == 2 * sc.n_waypoints
    x = torch.zeros(sc.n_uavs, enc.dim, dtype=torch.float64)
    x[:, sc.n_waypoints :] = 150.0
    p = enc.decode(x)
    assert p.shape == (sc.n_uavs, sc.n_points, 3)
    s = torch.tensor([u.start for u in sc.uavs], dtype=torch.float64)
    e = torch.tensor([u.target for u in sc.uavs], dtype=torch.float64)
    assert torch.equal(p[:, 0], s) and torch.equal(p[:, -1], e)
    t = torch.arange(1, sc.n_waypoints + 1, dtype=torch.float64) / (sc.n_waypoints + 1)
    chord = s[:, None, :2] + t[:, None] * (e - s)[:, None, :2]
    assert torch.allclose(p[:, 1:-1, :2], chord)
    ground = sc.terrain.height(p[:, 1:-1, 0], p[:, 1:-1, 1])
    z = p[:, 1:-1, 2]
    if altitude == "agl":
        assert torch.allclose(z - ground, torch.full_like(z, 150.0))
    else:
        assert torch.equal(z, torch.full_like(z, 150.0))


def test_plane_offsets_are_perpendicular_and_signed():
    sc = Scenario.paper_case(1)
    enc = PlaneEncoding(sc)
    x = torch.zeros(sc.n_uavs, enc.dim, dtype=torch.float64)
    x[:, : sc.n_waypoints] = 1000.0
    p = enc.decode(x)
    base = enc.decode(torch.zeros_like(x))
    shift = p[:, 1:-1, :2] - base[:, 1:-1, :2]
    d = torch.tensor([[u.target[0] - u.start[0], u.target[1] - u.start[1]] for u in sc.uavs],
                     dtype=torch.float64)
    assert torch.allclose(torch.linalg.vector_norm(shift, dim=-1), torch.tensor(1000.0,
                                                                                dtype=torch.float64))
    assert torch.allclose((shift * d[:, None]).sum(-1), torch.zeros(1, dtype=torch.float64),
                          atol=1e-6)
    cross = d[:, None, 0] * shift[..., 1] - d[:, None, 1] * shift[..., 0]
    assert (cross > 0).all()  # positive offsets are to the left of S -> E


def test_agl_is_clamped_to_ceiling():
    sc = Scenario.paper_case(1)
    enc = PlaneEncoding(sc)
    lo, hi = enc.bounds(dtype=torch.float64)
    p = enc.decode(hi)
    assert p[..., 2].max().item() <= sc.space[2]


@pytest.mark.parametrize("case", [1, 2, 3])
@pytest.mark.parametrize("kind", ["plane", "free"])
def test_bounds_keep_paths_in_space(case, kind):
    sc = Scenario.paper_case(case)
    enc = PlaneEncoding(sc, lateral_fraction=2.0) if kind == "plane" else FreeEncoding(sc)
    lo, hi = enc.bounds(dtype=torch.float64)
    assert lo.shape == hi.shape == (sc.n_uavs, enc.dim)
    assert (lo < hi).all()
    for corner in (lo, hi):
        for x in (corner, rand_in(lo, hi, 200, seed=case)):
            p = enc.decode(x)
            assert (p >= -1e-6).all()
            assert (p <= torch.tensor(sc.space, dtype=torch.float64) + 1e-6).all()


def test_default_lateral_box():
    sc = Scenario.paper_case(1)
    lo, hi = PlaneEncoding(sc).bounds(dtype=torch.float64)
    n = sc.n_waypoints
    lxy = math.hypot(99e3, 29e3)
    assert hi[0, :n].max().item() == pytest.approx(0.4 * lxy)
    # above-terrain altitudes start at the clearance the cost asks for
    assert sc.clearance_m == 10.0
    assert (lo[:, n:] == sc.clearance_m).all() and (hi[:, n:] == 500.0).all()
    # and follow the scenario's clearance
    high = Scenario.paper_case(1, clearance_m=40.0)
    assert (PlaneEncoding(high).bounds(dtype=torch.float64)[0][:, n:] == 40.0).all()
    assert (PlaneEncoding(sc, altitude="absolute").bounds()[0][:, n:] == 0).all()


def test_free_encoding_layout():
    sc = Scenario.paper_case(1, n_waypoints=2)
    enc = FreeEncoding(sc)
    x = torch.arange(sc.n_uavs * 6, dtype=torch.float64).reshape(sc.n_uavs, 6)
    p = enc.decode(x)
    assert p[0, 1].tolist() == [0.0, 1.0, 2.0] and p[0, 2].tolist() == [3.0, 4.0, 5.0]


@settings(max_examples=20, deadline=None)
@given(st.integers(1, 3), st.integers(1, 4), st.integers(0, 1000))
def test_decode_variants_agree(device, case, pop, seed):
    sc = Scenario.paper_case(case)
    enc = PlanningProblem(sc, dtype=torch.float64, device=device).encoding
    lo, hi = enc.bounds(device, dtype=torch.float64)
    g = torch.Generator(device=device).manual_seed(seed)
    x = lo[:, None] + (hi - lo)[:, None] * torch.rand((2, sc.n_uavs, pop, enc.dim), generator=g,
                                                      dtype=torch.float64, device=device)
    pop_paths = enc.decode_population(x)
    assert pop_paths.shape == (2, sc.n_uavs, pop, sc.n_points, 3)
    for i in range(pop):
        assert torch.allclose(enc.decode(x[:, :, i]), pop_paths[:, :, i])
    for u in range(sc.n_uavs):
        assert torch.allclose(enc.decode(x[:, u], uav=u), pop_paths[:, u])


def test_dtype_follows_and_shape_errors():
    sc = Scenario.paper_case(1)
    enc = PlanningProblem(sc).encoding
    assert isinstance(enc, PlaneEncoding)  # the default encoding
    lo, hi = enc.bounds()
    assert lo.dtype == torch.float32
    assert enc.decode(lo).dtype == torch.float32
    assert enc.decode(lo.double()).dtype == torch.float64
    with pytest.raises(ValueError, match="D=20"):
        enc.decode(lo[:, :5])
    with pytest.raises(ValueError, match="UAV axis"):
        enc.decode(lo[:2])
    with pytest.raises(ValueError, match="altitude"):
        PlaneEncoding(sc, altitude="msl")


@pytest.mark.parametrize("kind", ["agl", "absolute", "free"])
def test_decode_with_ground(kind):
    sc = Scenario.paper_case(3)
    enc = FreeEncoding(sc) if kind == "free" else PlaneEncoding(sc, altitude=kind)
    lo, hi = enc.bounds(dtype=torch.float64)
    x = rand_in(lo, hi, 4, seed=3).transpose(0, 1)  # (U, 4, D)
    paths, ground = enc.decode_population(x, with_ground=True)
    assert torch.equal(paths, enc.decode_population(x))
    if kind != "agl":
        assert ground is None  # nothing computed to decode
        return
    wp = paths[..., 1:-1, :]
    torch.testing.assert_close(ground, sc.terrain.height(wp[..., 0], wp[..., 1]), rtol=0, atol=1e-9)
    # and the cost terms from it are those computed without it
    pr = PlanningProblem(sc, encoding=enc, dtype=torch.float64)
    with_ground = C.path_terms(paths, pr.params, pr.surface, uav_dim=-2, ground=ground)
    without = C.path_terms(paths, pr.params, pr.surface, uav_dim=-2)
    for a, b in zip(with_ground, without, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-9)
    reps, rep_ground = enc.decode(x[:, 0], with_ground=True)
    assert rep_ground.shape == (sc.n_uavs, sc.n_waypoints)


def test_fleet_fitness_takes_encodings_without_ground():
    sc = Scenario.paper_case(1)
    enc = PlaneEncoding(sc)

    class PathsOnly:  # a user's encoding with the plain decode methods only (no with_ground)
        scenario = sc
        dim = enc.dim

        def surface(self, device, dtype):
            return enc.surface(device, dtype)

        def bounds(self, device=None, dtype=torch.float32):
            return enc.bounds(device, dtype)

        def decode(self, x):
            return enc.decode(x)

        def decode_population(self, x):
            return enc.decode_population(x)

    lo, hi = enc.bounds(dtype=torch.float64)
    x = rand_in(lo, hi, 5, seed=4).transpose(0, 1)  # (U, 5, D)
    reps = x[:, 0]
    custom = PlanningProblem(sc, encoding=PathsOnly(), dtype=torch.float64)
    default = PlanningProblem(sc, encoding=enc, dtype=torch.float64)
    torch.testing.assert_close(custom.fleet_fitness(x, reps), default.fleet_fitness(x, reps),
                               rtol=1e-12, atol=1e-12)
