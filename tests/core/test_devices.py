"""A device named without an index gets the current one of its accelerator, as its tensors do."""

from __future__ import annotations

import pytest
import torch

from torchiso.core.devices import resolve_device


@pytest.fixture
def accelerator(monkeypatch: pytest.MonkeyPatch) -> None:
    """This process sees CUDA with device 1 current (torch.cuda's answers, as on a GPU)."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "current_device", lambda: 1)


def test_the_cpu_and_indexed_devices_are_named_as_their_tensors(accelerator: None) -> None:
    assert resolve_device(None) == torch.device("cpu")
    assert resolve_device("cpu") == torch.device("cpu")
    assert torch.device("cpu:0") != torch.zeros(1).device  # the same mismatch on the CPU
    assert resolve_device("cpu:0") == torch.zeros(1).device
    assert resolve_device(torch.device("cuda:0")) == torch.device("cuda", 0)
    assert resolve_device("meta") == torch.device("meta")


def test_an_accelerator_without_index_gets_the_current_one(accelerator: None) -> None:
    assert torch.device("cuda") != torch.device("cuda", 1)  # why the resolution is needed
    assert resolve_device("cuda") == torch.device("cuda", 1)
    assert resolve_device(torch.device("cuda")) == torch.device("cuda", 1)


def test_without_the_accelerator_a_device_stays_for_torch_to_refuse(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("cuda") == torch.device("cuda")
    assert resolve_device("hpu") == torch.device("hpu")  # a device module this torch lacks


def test_the_uav_objects_resolve_the_device_they_are_given(monkeypatch: pytest.MonkeyPatch) -> None:
    """The problem, the analytic and grid surfaces and the zones keep the resolved device, so that
    on a GPU their tensors' ``cuda:0`` equals it (one surface per device in the encoding's cache)."""
    import numpy as np

    import torchiso.uav.ground.analytic as analytic
    import torchiso.uav.ground.grid as grid
    import torchiso.uav.problem as problem
    import torchiso.uav.zones as zones
    from torchiso.uav.ground import ElevationGrid
    from torchiso.uav.scenario import Scenario

    asked = []

    def spy(device: object = None) -> torch.device:
        asked.append(device)
        return torch.device("cpu")

    for module in (analytic, grid, problem, zones):
        monkeypatch.setattr(module, "resolve_device", spy)
    scenario = Scenario.paper_case(1)
    assert problem.PlanningProblem(scenario, device="cpu:0").device == torch.device("cpu")
    assert analytic.AnalyticSurface(scenario.terrain, "cpu:0").device == torch.device("cpu")
    raster = ElevationGrid.regular(np.zeros((3, 3)), 0.0, 0.0, 100.0, 100.0)
    assert grid.RasterSurface(raster, "cpu:0").device == torch.device("cpu")
    assert zones.ZoneSet([zones.CircleZone((0.0, 0.0), 100.0)], "cpu:0").device == torch.device("cpu")
    assert asked.count("cpu:0") == 4
