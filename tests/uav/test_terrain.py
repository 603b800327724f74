"""Terrain, eqs. (1)-(3), against values computed independently with numpy."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from torchiso.uav.ground import PAPER_PEAKS, AnalyticSurface, Peak, Terrain

A, B, C, D, E, F, G = 0.1, 0.01, 1.0, 0.1, 0.2, 0.4, 0.02
TABLE4 = [  # height m, centre km, slope km
    (130, 56, 82, 10, 10),
    (150, 75, 20, 10, 10),
    (300, 50, 45, 12, 12),
    (100, 22, 20, 8, 8),
    (150, 20, 70, 8, 8),
    (150, 77, 73, 10, 10),
]


def z_numpy(x_km: float, y_km: float) -> float:
    r = math.sqrt(x_km**2 + y_km**2)
    z1 = (
        np.sin(y_km + A)
        + B * np.sin(x_km)
        + C * np.cos(D * r)
        + E * np.cos(y_km)
        + F * np.sin(F * r)
        + G * np.cos(y_km)
    )
    z2 = sum(
        h * np.exp(-(((x_km - x0) / xs) ** 2) - ((y_km - y0) / ys) ** 2)
        for h, x0, y0, xs, ys in TABLE4
    )
    return float(max(z1, z2))


def test_paper_table4():
    t = Terrain.paper()
    assert (t.a, t.b, t.c, t.d, t.e, t.f, t.g) == (A, B, C, D, E, F, G)
    assert [(p.height, p.center[0] / 1000, p.center[1] / 1000, *p.slope_km) for p in t.peaks] == [
        tuple(float(v) for v in row) for row in TABLE4
    ]


def test_origin_by_hand():
    # z1(0, 0) = sin(0.1) + 0 + 1 + 0.2 + 0 + 0.02; peaks are negligible at the origin
    # (nearest peak 4 at (22, 20) km: 100 exp(-(22/8)^2 - (20/8)^2) ~ 3e-4 m)
    expected = math.sin(0.1) + 1.0 + 0.2 + 0.02
    z = Terrain.paper().height(torch.tensor(0.0, dtype=torch.float64), torch.tensor(0.0))
    assert z.item() == pytest.approx(expected, abs=1e-3)


def test_summit_of_peak_3():
    # at (50, 45) km the Gaussians sum to 300 + small contributions of the others
    z = Terrain.paper().height(torch.tensor([50_000.0], dtype=torch.float64), torch.tensor([45e3]))
    assert z.item() == pytest.approx(z_numpy(50, 45), rel=1e-12)
    assert 300.0 < z.item() < 301.0


@pytest.mark.parametrize(
    "x_km, y_km", [(1, 1), (100, 30), (56, 82), (33.3, 66.6), (0, 100), (75, 20), (90, 5)]
)
def test_matches_numpy(x_km, y_km):
    t = Terrain.paper()
    z = t.height(torch.tensor(x_km * 1000.0, dtype=torch.float64),
                 torch.tensor(y_km * 1000.0, dtype=torch.float64))
    assert z.dtype == torch.float64
    assert z.item() == pytest.approx(z_numpy(x_km, y_km), rel=1e-12, abs=1e-12)


def test_broadcasting_and_dtypes(device):
    t = Terrain.paper()
    x = torch.linspace(0, 100_000, 7, dtype=torch.float32, device=device)[:, None]
    y = torch.linspace(0, 100_000, 5, dtype=torch.float32, device=device)[None, :]
    z32 = t.height(x, y)
    assert z32.shape == (7, 5) and z32.dtype == torch.float32
    assert z32.device.type == device.type
    z64 = t.height(x.double(), y.double())
    assert z64.dtype == torch.float64
    ref = np.array([[z_numpy(a / 1000, b / 1000) for b in y[0].tolist()] for a in x[:, 0].tolist()])
    np.testing.assert_allclose(z64.cpu().numpy(), ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(z32.cpu().numpy(), ref, rtol=1e-5, atol=1e-4)


def test_base_is_of_order_one_metre():
    t = Terrain.paper().surface(dtype=torch.float64)
    g = torch.linspace(0, 100_000, 201, dtype=torch.float64)
    z1 = t.base(g[:, None], g[None, :])
    assert -3.0 < z1.min().item() < 0.0 < z1.max().item() < 3.0


def test_custom_peaks_and_no_peaks():
    flat = Terrain(peaks=())
    x = torch.tensor([10_000.0, 20_000.0], dtype=torch.float64)
    # eq. (3) with an empty sum z2 = 0
    surface = flat.surface(dtype=torch.float64)
    assert surface.peak_h.shape == (0,) and surface.peak_xy.shape == (0, 2)
    assert torch.equal(flat.height(x, x), surface.base(x, x).clamp(min=0.0))
    assert torch.equal(surface.height(x, x), flat.height(x, x))
    one = Terrain.from_peaks([Peak(200.0, (10_000.0, 10_000.0), (5.0, 5.0))])
    assert one.height(x[:1], x[:1]).item() == pytest.approx(200.0, abs=1e-9)
    assert len(PAPER_PEAKS) == 6


@settings(max_examples=50, deadline=None)
@given(st.floats(0, 100), st.floats(0, 100))
def test_z_is_max_of_parts(x_km, y_km):
    t = Terrain.paper()
    s = t.surface(dtype=torch.float64)
    x = torch.tensor(x_km * 1e3, dtype=torch.float64)
    y = torch.tensor(y_km * 1e3, dtype=torch.float64)
    z = t.height(x, y)
    assert z >= s.base(x, y) and z >= s.peaks_height(x, y)
    assert z.item() == pytest.approx(z_numpy(x_km, y_km), rel=1e-9, abs=1e-9)


def test_peaks_from_offsets_and_inputs_untouched(device):
    t = Terrain.paper().surface(device, torch.float64)
    g = torch.Generator().manual_seed(0)
    x = (torch.rand(40, 11, generator=g, dtype=torch.float64) * 100_000).to(device)
    y = (torch.rand(40, 11, generator=g, dtype=torch.float64) * 100_000).to(device)
    x0, y0 = x.clone(), y.clone()
    _, centres, _ = Terrain.paper().peak_tensors(device, torch.float64)
    assert torch.equal(centres, t.peak_xy)
    col = (-1, 1, 1)
    dx, dy = x - centres[:, 0].view(col), y - centres[:, 1].view(col)
    d2 = (dx * dx).addcmul_(dy, dy)  # as the threat samples compute it
    # Table 4's peaks are isotropic: eq. (2) from the squared distances, as peaks_height does
    assert t.isotropic
    assert torch.equal(t.peaks_from_squared_distance(d2), t.peaks_height(x, y))
    # the general form (dx / xs)^2 + (dy / ys)^2 agrees to rounding
    z2 = t.peaks_from_offsets(dx.clone(), dy.clone())
    torch.testing.assert_close(z2, t.peaks_height(x, y), rtol=1e-12, atol=1e-12)
    t.height(x, y)
    assert torch.equal(x, x0) and torch.equal(y, y0)  # only temporaries are written in place


def test_anisotropic_peaks_use_the_offsets(device):
    t = Terrain.from_peaks([Peak(200.0, (30_000.0, 40_000.0), (6.0, 12.0)),
                            Peak(120.0, (70_000.0, 60_000.0), (10.0, 10.0))])
    assert not t.isotropic
    t = t.surface(device, torch.float64)
    assert not t.isotropic
    x = torch.tensor([30_000.0, 36_000.0, 30_000.0, 70_000.0], dtype=torch.float64, device=device)
    y = torch.tensor([40_000.0, 40_000.0, 52_000.0, 60_000.0], dtype=torch.float64, device=device)
    # one e-folding length along x (6 km) and along y (12 km) from the first summit
    z2 = t.peaks_height(x, y).cpu()
    assert z2[0].item() == pytest.approx(200.0 + 120.0 * math.exp(-(40**2 + 20**2) / 100), rel=1e-12)
    assert z2[1].item() == pytest.approx(200.0 / math.e + 120.0 * math.exp(-(34**2 + 20**2) / 100),
                                         rel=1e-12)
    assert z2[2].item() == pytest.approx(200.0 / math.e + 120.0 * math.exp(-(40**2 + 8**2) / 100),
                                         rel=1e-12)
    assert z2[3].item() == pytest.approx(120.0 + 200.0 * math.exp(-(40 / 6) ** 2 - (20 / 12) ** 2),
                                         rel=1e-12)
    with pytest.raises(ValueError, match="not isotropic"):
        t.peaks_from_squared_distance(torch.zeros(2, 3, dtype=torch.float64, device=device))


def test_surface_holds_the_tensors(device):
    t = Terrain.paper()
    assert not hasattr(t, "_cache")  # the terrain is data; the surface holds the tensors
    s = t.surface(device, torch.float64)
    assert isinstance(s, AnalyticSurface) and s.terrain is t
    assert s.peak_h.device.type == device.type and s.peak_h.dtype == torch.float64
    assert s.peak_h.tolist() == [float(row[0]) for row in TABLE4]
    assert s.peak_xy.tolist() == [[1000.0 * row[1], 1000.0 * row[2]] for row in TABLE4]
    assert s.peak_slope_m.tolist() == [[1000.0 * row[3], 1000.0 * row[4]] for row in TABLE4]
    assert s.exponent_scale.tolist() == pytest.approx([-1.0 / (1000.0 * row[3]) ** 2 for row in TABLE4])
    h, xy, slope = t.peak_tensors(device, torch.float64)
    assert torch.equal(h, s.peak_h) and torch.equal(xy, s.peak_xy) and torch.equal(slope, s.peak_slope_m)
    x = torch.tensor([1000.0, 56_000.0], dtype=torch.float64, device=device)
    y = torch.tensor([1000.0, 82_000.0], dtype=torch.float64, device=device)
    assert s.height(x, y).cpu().tolist() == pytest.approx([z_numpy(1, 1), z_numpy(56, 82)],
                                                          rel=1e-12)
    torch.testing.assert_close(s.height(x, y), t.height(x, y), rtol=0, atol=0)
