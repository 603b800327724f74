import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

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


@pytest.fixture(scope="session")
def mission_raw():
    """MAVSDK's MissionRaw plugin, offline: a raw connection fed one PX4 heartbeat (its
    QGroundControl plan importer then runs without a vehicle)."""
    mavsdk = pytest.importorskip("mavsdk")
    pytest.importorskip("pymavlink")
    from mavsdk.plugins.mission_raw import MissionRaw
    from pymavlink.dialects.v20 import common as mav2

    m = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    m.add_any_connection("raw://")
    m.subscribe_raw_bytes_to_be_sent(lambda b: None)
    enc = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = enc.heartbeat_encode(mav2.MAV_TYPE_QUADROTOR, mav2.MAV_AUTOPILOT_PX4, 0, 0, 0)
    m.pass_received_raw_bytes(bytes(hb.pack(enc)))
    system = m.first_autopilot(2.0)
    assert system is not None
    yield MissionRaw(system)
    m.destroy()


ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def run_script():
    """Run Python code in a fresh interpreter on this checkout: ``run_script(code, *argv)``."""
    def run(code: str, *args: str) -> subprocess.CompletedProcess[str]:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args], env=env,
                              capture_output=True, text=True, timeout=120)

    return run


@pytest.fixture
def sigint_default():
    """``preexec_fn`` for a child that a test stops with SIGINT: Ctrl-C's default action back.
    A shell without job control starts its background jobs with SIGINT ignored, their children
    inherit that, and Python (as torchiso's CLI) leaves an inherited SIG_IGN alone."""
    def restore() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    return restore


@pytest.fixture
def has_footer():
    """Whether an ``.rrd`` file is whole: rerun's own reader loads it as a store (footer read)."""
    rr = pytest.importorskip("rerun")

    def check(path: Path) -> bool:
        try:
            rr.chunk.RrdReader(str(path)).store()
        except Exception:
            return False
        return True

    return check


@pytest.fixture
def rrd_verify():
    """``rerun rrd verify PATH`` (footer checks on, as by default) with the CLI of the installed
    Rerun SDK: ``rrd_verify(path)`` -> the finished process (``returncode`` 0: accepted)."""
    pytest.importorskip("rerun_cli")

    from torchiso.monitors.rerun.recover import RERUN_CLI  # not ``python -m rerun_cli``: exits 0

    def run(path: Path) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-c", RERUN_CLI, "rrd", "verify", str(path)],
                              capture_output=True, text=True, timeout=120,
                              env={**os.environ, "RUST_LOG": "error"})

    return run
