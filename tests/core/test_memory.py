"""The chunk length from a memory budget, and the planner's per-path-point model on top of it."""

import pytest
import torch

from torchiso.core.memory import available_memory, items_per_chunk


def test_the_budget_over_the_bytes_per_item():
    cpu = torch.device("cpu")
    assert items_per_chunk(None, 10_000, bytes_per_item=300.0, device=cpu) == 33
    assert items_per_chunk(None, 100, bytes_per_item=300.0, device=cpu) == 1  # at least one
    assert items_per_chunk(7, None, bytes_per_item=300.0, device=cpu) == 7
    default = items_per_chunk(None, None, bytes_per_item=1000.0, device=cpu)
    assert default == max(1, available_memory(cpu) // 4 // 1000)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"chunk_size": 0}, "chunk_size must be a positive integer, got 0"),
    ({"chunk_size": True}, "chunk_size must be a positive integer, got True"),
    ({"max_memory": -5}, "max_memory must be a positive number of bytes, got -5"),
])
def test_bad_values_are_one_line_errors(kwargs, message):
    args = {"chunk_size": None, "max_memory": None, **kwargs}
    with pytest.raises(ValueError, match=message):
        items_per_chunk(args["chunk_size"], args["max_memory"], bytes_per_item=10.0,
                        device=torch.device("cpu"))


def test_the_planner_keeps_its_names_and_model():
    from torchiso.uav import planner

    # its 0.2 name of the memory model, now in torchiso.core.memory
    with pytest.warns(DeprecationWarning, match=r"^torchiso.uav.planner.available_memory moved to "
                                                r"torchiso.core.memory;"):
        assert planner.available_memory is available_memory
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        planner.nothing  # noqa: B018
    # 160 B a point, 12 points, 6 paths an individual, float64 counts double
    n = planner.resolve_chunk_size(None, 10**6, paths_per_individual=6, points=12,
                                   device=torch.device("cpu"), dtype=torch.float64)
    assert n == int(10**6 // (planner.BYTES_PER_PATH_POINT * 2 * 12 * 6)) == 43
