"""Measure the flight envelope of the JSBSim aircraft in closed loop, wings level, calm air.

    python experiments/flight/measure_envelope.py [--aircraft etrainer25 c172x] [--dt S]

Per airspeed: the throttle is fixed (full for the climb, idle for the descent) and the elevator
holds the airspeed (the pitch commanded from the airspeed error by a PI, flown by the runner's
pitch PID); wings level by a PID on the ailerons. After ``SETTLE_S`` the path angle is averaged
over ``HOLD_S`` while the airspeed stays within 0.5 m/s of the target, plus ``asin(dv/dt / g)``
of what speed is still gained or lost (a line fitted to the airspeed): the steepest climb at full
power and the steepest descent at idle at that airspeed. The stall: idle power, the path angle held
at zero (the pitch rises as the speed bleeds); the stall speed is the airspeed at which the
aircraft can no longer hold it (the path angle below -2 degrees), decelerating at under 1 m/s^2.
Prints the table and the ``Envelope`` constants of ``torchiso/uav/flight/jsbsim/envelopes.py``.
"""

from __future__ import annotations

import argparse
import math
import shutil
import tempfile

import numpy as np

from torchiso.uav.flight.jsbsim.aircraft import AIRCRAFT
from torchiso.uav.flight.jsbsim.runner import FT, _Start

SPEEDS = {"etrainer25": (12.0, 14.0, 16.0, 18.0, 20.0), "c172x": (40.0, 45.0, 50.0, 55.0, 60.0)}
#: Altitude of the runs, m above sea level: the climb starts 200 m below it, the descent 300 m
#: above, so that the hold is flown within a few hundred metres of it.
ALT_M = 600.0
SETTLE_S, HOLD_S = 40.0, 20.0


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


def _fly(name: str, speed: float, throttle: float, dt: float, stall: bool = False) -> float:
    """The mean path angle (degrees) flown at ``speed`` with the throttle at ``throttle``; with
    ``stall``, the airspeed at which level flight is lost."""
    import jsbsim

    ac = AIRCRAFT[name]
    g = ac.gains
    climb = throttle > 0.5
    alt = ALT_M if stall else ALT_M - 200.0 if climb else ALT_M + 300.0
    logs = tempfile.mkdtemp(prefix="torchiso-envelope-")
    try:
        init = _Start(jsbsim, ac, logs, dt, 36.6, -84.25, alt, 0.0, np.zeros(2),
                      np.array([0.0, speed]), 0.0)
        try:
            fdm = init.fdm(trim=True)
        except jsbsim.TrimFailureError:
            fdm = init.fdm(trim=False)
        i_pitch = -float(fdm["fcs/elevator-cmd-norm"])
        theta0 = float(fdm["attitude/theta-rad"])
        i_speed, i_bank, t = 0.0, 0.0, 0.0
        gammas: list[tuple[float, float, float]] = []
        kp_v, ki_v = 0.03, 0.006  # pitch (rad) per m/s of excess airspeed, and per m
        while t < SETTLE_S + HOLD_S + (60.0 if stall else 0.0):
            vt = fdm["velocities/vt-fps"] * FT
            gamma = fdm["flight-path/gamma-rad"]
            theta, alpha = fdm["attitude/theta-rad"], fdm["aero/alpha-rad"]
            if not all(map(math.isfinite, (vt, gamma, theta))):
                raise RuntimeError(f"{name} at {speed} m/s: the state became non-finite")
            if stall:
                # idle after a 5 s settle at the starting speed; hold the path angle at zero
                target_gamma = 0.0
                i_speed = _clip(i_speed + 0.3 * (target_gamma - gamma) * dt, -0.3, 0.3)
                theta_c = target_gamma + alpha + i_speed
                fdm["fcs/throttle-cmd-norm"] = g.throttle_trim if t < 5.0 else 0.0
                if t > 10.0 and gamma < math.radians(-2.0):
                    return vt
            else:
                e_v = vt - speed
                i_speed = _clip(i_speed + ki_v * e_v * dt, -0.5, 0.5)
                theta_c = theta0 + kp_v * e_v + i_speed
                fdm["fcs/throttle-cmd-norm"] = throttle
                if t > SETTLE_S and abs(e_v) < 0.5:
                    gammas.append((t, gamma, vt))
            e_pitch = theta_c - theta
            i_pitch = _clip(i_pitch + g.pitch_ki * e_pitch * dt, -0.5, 0.5)
            fdm["fcs/elevator-cmd-norm"] = _clip(
                -(g.pitch_kp * e_pitch + i_pitch - g.pitch_rate_kd * fdm["velocities/q-rad_sec"]),
                -1.0, 1.0)
            e_bank = -fdm["attitude/phi-rad"]
            i_bank = _clip(i_bank + g.bank_ki * e_bank * dt, -0.3, 0.3)
            fdm["fcs/aileron-cmd-norm"] = _clip(g.aileron_sign * (
                g.bank_kp * e_bank + i_bank - g.roll_rate_kd * fdm["velocities/p-rad_sec"]), -1, 1)
            fdm["fcs/rudder-cmd-norm"] = _clip(-g.yaw_beta_k * fdm["aero/beta-rad"], -1.0, 1.0)
            fdm["fcs/mixture-cmd-norm"] = 1.0
            fdm.run()
            t += dt
    finally:
        shutil.rmtree(logs, ignore_errors=True)
    if stall:
        return math.nan
    if len(gammas) < 0.5 * HOLD_S / dt:
        return math.nan  # the speed was not held
    # what speed is still gained or lost is energy: the steady angle is gamma + vdot / g
    t_s, gamma_rad, v_mps = np.asarray(gammas).T
    vdot = np.polyfit(t_s, v_mps, 1)[0]
    return math.degrees(float(np.mean(gamma_rad)) + math.asin(vdot / 9.80665))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--aircraft", nargs="+", default=sorted(SPEEDS), choices=sorted(SPEEDS))
    p.add_argument("--dt", type=float, default=1.0 / 120.0)
    args = p.parse_args(argv)
    for name in args.aircraft:
        speeds = SPEEDS[name]
        climb = [_fly(name, v, 1.0, args.dt) for v in speeds]
        idle = [_fly(name, v, 0.0, args.dt) for v in speeds]
        stall = _fly(name, speeds[0], 0.0, args.dt, stall=True)
        print(f"{name}: stall {stall:.2f} m/s (wings level, idle, at {ALT_M:g} m)")
        print(f"{'airspeed m/s':>13} {'climb deg':>10} {'idle descent deg':>17}")
        for v, c, d in zip(speeds, climb, idle, strict=True):
            print(f"{v:>13g} {c:>10.2f} {d:>17.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
