"""torchiso's autopilot for the JSBSim cross-check: one law for every airframe, gains per airframe.

Lateral: L1 guidance (Park, Deyst and How 2004, in ArduPilot's waypoint form) with
``L1 = zeta T V / pi``, ``K = 4 zeta^2``, ``eta = asin(clip(e / L1, +-1/sqrt 2)) + chi_err`` and a
lateral acceleration ``a = -K V^2 sin(eta) / L1`` (``e`` cross-track, positive right;
``chi_err`` course minus track), flown as the bank ``phi_c = atan(a / g)`` within the bank limit
by a PID on the ailerons. Vertical: ``gamma_c = gamma_leg + k_h (z_ref - z) / V``, limited,
flown as the pitch ``theta_c = gamma_c + alpha + k_i int(gamma_c - gamma)`` by a PID on the
elevator. Speed: a PI on the throttle holds the leg's horizontal ground speed, or the airspeed
floor when that is higher (the error is ``max(V_c - V_g, V_floor - V_air)``). Rudder: sideslip
feedback. docs/MODEL.md, "Flying a mission in JSBSim".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .aircraft import Gains
from .route import G_MPS2, Route

__all__ = ["Autopilot", "Commands", "State"]


@dataclass
class State:
    """What the autopilot reads each step: local metres, ground velocity m/s (east, north, up),
    true airspeed, attitude and body rates (rad, rad/s), angle of attack, flight-path angle."""

    x: float
    y: float
    z: float
    ve: float
    vn: float
    vu: float
    airspeed: float
    phi: float
    theta: float
    p: float
    q: float
    alpha: float
    gamma: float
    beta: float


@dataclass
class Commands:
    aileron: float
    elevator: float
    rudder: float
    throttle: float


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


class Autopilot:
    """The control law with its integrators; :meth:`step` is called once per time step."""

    def __init__(self, gains: Gains, route: Route, floor_mps: float, dt: float) -> None:
        self.g, self.route, self.floor, self.dt = gains, route, floor_mps, dt
        self.leg = 0
        self.i_bank = self.i_gamma = self.i_pitch = 0.0
        self.i_speed = gains.throttle_trim

    def bank_command(self, s: State, speed: float) -> float:
        g, k = self.g, self.leg
        _, cross = self.route.progress(k, s.x, s.y)
        ux, uy = self.route.dir_xy[k]
        l1 = max(g.l1_damping * g.l1_period_s * speed / math.pi, 1.0)  # metres
        nu1 = math.asin(_clip(cross / l1, -0.7071, 0.7071))
        chi_err = math.atan2(s.ve * uy - s.vn * ux, s.ve * ux + s.vn * uy)
        eta = _clip(nu1 + chi_err, -0.5 * math.pi, 0.5 * math.pi)
        accel = -4.0 * g.l1_damping ** 2 * speed * speed * math.sin(eta) / l1
        return _clip(math.atan(accel / G_MPS2), -g.bank_limit_rad, g.bank_limit_rad)

    def gamma_command(self, s: State, speed: float) -> float:
        r, k = self.route, self.leg
        along, _ = r.progress(k, s.x, s.y)
        along = _clip(along, 0.0, r.length_m[k])
        z_ref = r.points_m[k, 2] + along * math.tan(r.slope_rad[k])
        gamma = r.slope_rad[k] + self.g.height_gain_per_s * (z_ref - s.z) / max(speed, 1.0)
        return _clip(gamma, -self.g.gamma_limit_rad, self.g.gamma_limit_rad)

    def step(self, s: State) -> Commands:
        g, dt = self.g, self.dt
        while self.leg < self.route.legs - 1 and self.route.switch(self.leg, s.x, s.y):
            self.leg += 1
        vg = math.hypot(s.ve, s.vn)
        speed = max(vg, 1.0)

        e_bank = self.bank_command(s, speed) - s.phi
        self.i_bank = _clip(self.i_bank + g.bank_ki * e_bank * dt, -0.3, 0.3)
        aileron = g.aileron_sign * (g.bank_kp * e_bank + self.i_bank - g.roll_rate_kd * s.p)

        gamma_c = self.gamma_command(s, speed)
        self.i_gamma = _clip(self.i_gamma + g.gamma_ki * (gamma_c - s.gamma) * dt, -0.2, 0.2)
        # the pitch that flies gamma_c at the present angle of attack, banked
        theta_c = gamma_c + s.alpha * math.cos(s.phi) + self.i_gamma
        e_pitch = theta_c - s.theta
        self.i_pitch = _clip(self.i_pitch + g.pitch_ki * e_pitch * dt, -0.5, 0.5)
        # a positive elevator command pitches the nose down
        elevator = -(g.pitch_kp * e_pitch + self.i_pitch - g.pitch_rate_kd * s.q)

        e_speed = max(self.route.speeds_mps[self.leg] - vg, self.floor - s.airspeed)
        throttle = g.speed_kp * e_speed + self.i_speed
        # the integrator stops while the throttle is saturated in the error's direction
        if not ((throttle >= 1.0 and e_speed > 0) or (throttle <= 0.0 and e_speed < 0)):
            self.i_speed += g.speed_ki * e_speed * dt
        return Commands(_clip(aileron, -1.0, 1.0), _clip(elevator, -1.0, 1.0),
                        _clip(-g.yaw_beta_k * s.beta, -1.0, 1.0), _clip(throttle, 0.0, 1.0))
