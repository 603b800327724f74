"""The README picture of a closed-loop mission: the Rerun viewer on the Jacksboro mission's
recording, the time cursor on ``mission_time`` after the last decision.

The mission is flown as ``torchiso mission examples/jacksboro.toml --events
examples/jacksboro_events.toml`` flies it (seed 0, re-plans under 0.5 s), recorded with the
height exaggerated 5 times (a DEM's relief); the viewer runs headless and the layout and camera
are those of ``experiments/recording/screenshot.py`` (its :func:`picture_layout`, :func:`eye_over`)::

    python experiments/mission/screenshot.py [--rrd mission.rrd] [--at 900] \
        [--out docs/images/mission_rerun.png]
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _recording_shot():
    spec = importlib.util.spec_from_file_location("recording_screenshot",
                                                  ROOT / "experiments" / "recording" / "screenshot.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rrd", default=None, help="the recording (default: fly and record it)")
    parser.add_argument("--at", type=float, default=None, help="mission time shown, s (default: the end)")
    parser.add_argument("--out", default=str(ROOT / "docs" / "images" / "mission_rerun.png"))
    parser.add_argument("--width", type=int, default=1400)
    parser.add_argument("--port", type=int, default=9878)
    args = parser.parse_args()


    from torchiso.monitors.rerun import RerunRecorder
    from torchiso.uav.closedloop import Mission, read_events
    from torchiso.uav.closedloop.timeline import MissionRecording
    from torchiso.uav.scenario import Scenario

    shot = _recording_shot()
    sc = Scenario.from_file(ROOT / "examples" / "jacksboro.toml")
    tmp = Path(tempfile.mkdtemp(prefix="torchiso-mission-shot-"))
    rrd = Path(args.rrd) if args.rrd else tmp / "mission.rrd"
    at = args.at
    if not rrd.exists():
        m = Mission(sc, read_events(ROOT / "examples" / "jacksboro_events.toml", sc), replan_budget_s=0.5)
        m.run()
        at = m.t_s if at is None else at
        with RerunRecorder(rrd, recording_name="mission Jacksboro", vertical_exaggeration=5.0) as rec:
            MissionRecording(rec).log(m)
    at = 900.0 if at is None else at
    def at_mission_time(viewer, store):
        viewer.set_time("mission_time", duration=at, play_state="paused", recording=store)

    shot.picture(rrd, shot.eye_over(*sc.space_box), at_mission_time, Path(args.out),
                 tmp / "screenshot.png", width=args.width, port=args.port)
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
