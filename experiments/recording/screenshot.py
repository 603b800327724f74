"""The README picture: a screenshot of the Rerun viewer on a recording of paper case 3.

The recording is the default plan of case 3 (6 UAVs, population 50, 100 generations, seed 0),
written by the command line::

    torchiso plan --case 3 --rrd case3.rrd

The viewer runs headless (``rerun.Viewer.spawn(headless=True)``); without a GPU
it needs a software Vulkan driver, on Debian/Ubuntu Mesa's lavapipe::

    apt-get install -y mesa-vulkan-drivers

It opens the recording, moves the time cursor to the last generation, changes the recording's
planning layout for the picture (side panels collapsed, a fixed camera, see
:func:`picture_layout`) and saves the window (1920 x 1080); the PNG is then scaled down with
Pillow (``--width``)::

    python experiments/recording/screenshot.py [--rrd case3.rrd] [--out docs/images/case3_rerun.png]
    python experiments/recording/screenshot.py --scenario examples/jacksboro.toml --exaggeration 5 \
        --out docs/images/jacksboro_rerun.png

``--rrd`` is recorded first if the file does not exist. With ``--scenario`` the default plan of that
scenario is recorded (``--exaggeration``: the display's height factor; a DEM's relief needs less
than the paper's 50) and the camera is set from its planning space.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def picture_layout(blueprint: dict, eye: dict) -> dict:
    """The recording's planning layout (as the viewer reads it), changed for the picture: the
    side, time and top panels collapsed, the events/parameters tabs left out, and a fixed camera
    on the 3-D view."""
    bp = {k: dict(v) for k, v in blueprint.items()}
    for path, archetypes in list(bp.items()):
        view = archetypes.get("ViewBlueprint")
        if view and view.get("class_identifier") == "3D":
            bp[f"{path}/EyeControls3D"] = {"EyeControls3D": eye}
        container = archetypes.get("ContainerBlueprint")
        if container and container.get("container_kind") == "Vertical":
            tabs = [c for c in container["contents"]
                    if bp.get(c, {}).get("ContainerBlueprint", {}).get("container_kind") == "Tabs"]
            keep = [c for c in container["contents"] if c not in tabs]
            archetypes["ContainerBlueprint"] = {**container, "contents": keep,
                                                "row_shares": [1.0] * len(keep)}
            gone = [*tabs, *(v for t in tabs for v in bp[t]["ContainerBlueprint"]["contents"])]
            for key in [k for k in bp if any(k == g or k.startswith(g + "/") for g in gone)]:
                del bp[key]
    for panel in ("/blueprint_panel", "/selection_panel", "/top_panel"):
        bp[panel] = {"PanelBlueprint": {"state": "Collapsed"}}
    bp["/time_panel"] = {"TimePanelBlueprint": {
        **bp.get("/time_panel", {}).get("TimePanelBlueprint", {}), "state": "Collapsed"}}
    return bp


# Camera of the 3-D view, display units (km, height x50): from the south-west, above.
EYE = {"position": [-20.0, -48.0, 60.0], "look_target": [52.0, 52.0, 0.0], "eye_up": [0.0, 0.0, 1.0]}


def eye_over(low_m: tuple, high_m: tuple) -> dict:
    """The camera of :data:`EYE` for another planning space ``[low, high]`` (metres): the same
    place relative to the space, in display kilometres."""
    (x0, y0, _), (x1, y1, _) = low_m, high_m
    w, h = (x1 - x0) / 1000.0, (y1 - y0) / 1000.0
    return {"position": [x0 / 1000.0 - 0.2 * w, y0 / 1000.0 - 0.48 * h, 0.6 * max(w, h)],
            "look_target": [x0 / 1000.0 + 0.52 * w, y0 / 1000.0 + 0.52 * h, 0.0],
            "eye_up": [0.0, 0.0, 1.0]}



def picture(rrd: Path, eye, set_time, out: Path, raw: Path, *, width: int, port: int) -> None:
    """Open ``rrd`` in a headless viewer, move it to ``set_time(viewer, store)``, lay it out
    (:func:`picture_layout` seen from ``eye``), screenshot it to ``raw`` and write ``out``: at
    most ``width`` pixels wide, a PNG of 256 colours where the full one passes 400 KiB."""
    from PIL import Image
    from rerun import Viewer

    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    viewer = Viewer.spawn(headless=True, port=port, executable_path=exe, hide_welcome_screen=True)
    try:
        store = viewer.open(str(rrd.resolve())).store_ids[0]
        set_time(viewer, store)
        time.sleep(1.0)
        viewer.set_blueprint(picture_layout(viewer.get_blueprint(store_id=store).blueprint, eye),
                             store_id=store)
        time.sleep(3.0)  # let the software rasterizer paint a few frames
        viewer.save_screenshot(str(raw))
    finally:
        viewer.quit()
    img = Image.open(raw).convert("RGB")
    if img.width > width:
        img = img.resize((width, round(img.height * width / img.width)), Image.LANCZOS)
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out, optimize=True)
    if out.stat().st_size > 400_000:
        img.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
            out, optimize=True)
    print(f"wrote {out} ({img.width} x {img.height}, {out.stat().st_size / 1024:.0f} KiB) from {rrd}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rrd", default=None, help="recording (default: record case 3 to a temp file)")
    parser.add_argument("--out", default=str(ROOT / "docs" / "images" / "case3_rerun.png"))
    parser.add_argument("--width", type=int, default=1400, help="width of the saved PNG (px)")
    parser.add_argument("--port", type=int, default=9877)
    parser.add_argument("--scenario", default=None, help="record this scenario file's default plan")
    parser.add_argument("--exaggeration", type=float, default=50.0, help="display height factor")
    args = parser.parse_args()


    from torchiso.cli import main as cli
    from torchiso.monitors.rerun import read_properties

    tmp = Path(tempfile.mkdtemp(prefix="torchiso-shot-"))
    rrd = Path(args.rrd) if args.rrd else tmp / "plan.rrd"
    eye = EYE
    if args.scenario is not None:
        from torchiso.monitors.rerun import RerunRecorder
        from torchiso.uav import Scenario
        from torchiso.uav.planner import Planner
        from torchiso.uav.recording import PlanRows

        sc = Scenario.from_file(args.scenario)
        eye = eye_over(*sc.space_box)
        if not rrd.exists():
            planner = Planner(sc, "gwo", 50, 100, seed=0)
            with RerunRecorder(rrd, recording_name=sc.name,
                               vertical_exaggeration=args.exaggeration) as rec:
                rec.attach(planner, rows=PlanRows)
                planner.run()
    elif not rrd.exists():
        code = cli(["plan", "--case", "3", "--rrd", str(rrd), "--quiet"])
        if code not in (0, 1):
            return code
    iters = int(read_properties(rrd)["plan"]["iters"])

    def at_last_generation(viewer, store):
        viewer.set_time("generation", sequence=iters, play_state="paused", recording=store)

    picture(rrd, eye, at_last_generation, Path(args.out), tmp / "screenshot.png", width=args.width,
            port=args.port)
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
