import os

import pytest
import torch


def pytest_addoption(parser):
    parser.addoption("--device", default=None, help="torch device for the suite (default: cpu, "
                     "or $TORCHISO_DEVICE)")


def _device_name(config) -> str:
    return config.getoption("--device") or os.environ.get("TORCHISO_DEVICE") or "cpu"


def pytest_report_header(config):
    return f"torchiso test device: {_device_name(config)}"


@pytest.fixture(scope="session")
def device(request) -> torch.device:
    """The device of the tests that take this fixture: ``--device`` or ``$TORCHISO_DEVICE``
    (``cuda`` on a GPU machine, see experiments/speed/gpu_check.sh), else the CPU."""
    name = _device_name(request.config)
    if name.startswith("cuda") and not torch.cuda.is_available():
        pytest.skip("CUDA requested but not available")
    return torch.device(name)
