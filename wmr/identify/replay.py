"""A log's wheel commands replayed open loop on a plant, and the residual per signal: the gap
between the plant and the robot (or run) that wrote the log.

The replay scenario is the log's: control period = the log's sample period, duration = its
span, initial velocities from its first wheel speeds and gyro, initial pose from its first pose
(or the origin), no disturbance. The robot is ``scenario``'s (default: the paper robot with the
log's wheel radius and half track) and so is the actuator; a torque log is replayed on an
unlimited torque source by default (the log's torques are the ones the motors applied), a
voltage log needs a scenario with a DC motor (``[actuator] kind = "dc"``): each step commands
the torque ``c (u_k - k_e G w_k)`` of the logged voltage at the measured wheel speed, for which
the motor's driver holds ``u_k`` again (back-EMF feed-forward, :mod:`wmr.actuators`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from wmr.api import Controller
from wmr.errors import ConfigError

#: a log's times must lie on a grid ``t_0 + k dt`` within this fraction of dt to be replayed
GRID_TOLERANCE = 1e-6


class Replay(Controller):
    """Returns the logged wheel torques of each step (a torque log), or the torques of the
    logged voltages at the measured wheel speeds (a voltage log on a DC motor)."""

    name = "replay"

    def __init__(self, log):
        self._volts = not log.has_torques
        a, b = (log.u_r, log.u_l) if self._volts else (log.tau_r, log.tau_l)
        self._a, self._b = a.tolist(), b.tolist()

    def reset(self, m) -> None:
        if self._volts:
            if m.actuator is None or m.actuator.kind != "dc":
                raise ConfigError(
                    "u_r: a voltage log replays on a DC motor; give --scenario with "
                    "[actuator] kind = 'dc'"
                )
            self._torque = m.actuator.applied_torque

    def compute(self, m) -> tuple[float, float]:
        k = m.step
        if self._volts:
            return (
                self._torque(self._a[k], m.wheel_speed_r),
                self._torque(self._b[k], m.wheel_speed_l),
            )
        return self._a[k], self._b[k]


def replay_scenario(log, scenario=None):
    """The scenario of ``log``'s replay (module docstring) on ``scenario``'s robot."""
    from wmr.actuators import ActuatorSpec
    from wmr.model import RobotSpec
    from wmr.scenario import InitialState, Scenario
    from wmr.scenario.references import VelocityReference
    from wmr.scenario.tuning import TUNED_GAINS

    t = log.t
    n = len(t) - 1
    dt = (t[-1] - t[0]) / n
    off = np.abs(t - t[0] - dt * np.arange(n + 1))
    if off.max() > GRID_TOLERANCE * dt:
        k = int(off.argmax())
        raise ConfigError(
            f"time: a replay needs a fixed sample period; sample {k} lies "
            f"{off[k]:.3g} s off the {dt:.6g} s grid"
        )
    pose = tuple(float(p[0]) for p in log.pose) if log.pose is not None else (0.0, 0.0, 0.0)
    initial = InitialState(v=float(log.v[0]), omega=float(log.omega[0]), pose=pose)
    if scenario is None:
        scenario = Scenario(
            name=f"replay-{log.name}",
            mode="velocity",
            duration=n * dt,
            reference=VelocityReference(v=0.0, omega=0.0),
            gains=TUNED_GAINS,
            robot=RobotSpec(wheel_radius=log.wheel_radius, half_track=log.half_track),
            actuator=ActuatorSpec(kind="torque", torque_limit=math.inf),
            control_dt=dt,
        )
    return replace(
        scenario,
        name=f"replay-{log.name}",
        mode="velocity",
        duration=n * dt,
        control_dt=dt,
        record_every=1,
        reference=VelocityReference(v=0.0, omega=0.0),
        initial=initial,
        disturbances=(),
        noise=replace(scenario.noise, v=0.0, omega=0.0),
        events=(),
    )


def residuals(log, trace) -> dict:
    """Per signal, the replay's minus the log's: ``{"signal [unit]": {"rms", "max_abs"}}``
    (wheel speeds, gyro, the forward velocity from the wheel speeds, and the pose if logged)."""
    r, R = log.wheel_radius, log.half_track
    v, w = trace["v"], trace["omega"]
    if "wheel_speed_r" in trace:  # MuJoCo: its encoders
        wr, wl = trace["wheel_speed_r"], trace["wheel_speed_l"]
    else:  # the ideal plant rolls without slip
        wr, wl = (v + R * w) / r, (v - R * w) / r
    pairs = [
        ("wheel_speed_r [rad/s]", wr, log.wheel_speed_r),
        ("wheel_speed_l [rad/s]", wl, log.wheel_speed_l),
        ("gyro_z [rad/s]", w, log.gyro_z),
        ("v [m/s]", v, log.v),
    ]
    if log.pose is not None:
        pairs += [
            ("x [m]", trace["x"], log.pose[0]),
            ("y [m]", trace["y"], log.pose[1]),
            ("theta [rad]", trace["theta"], log.pose[2]),
        ]
    out = {}
    for name, sim, logged in pairs:
        d = np.asarray(sim) - np.asarray(logged)
        out[name] = {"rms": float(np.sqrt(np.mean(d * d))), "max_abs": float(np.max(np.abs(d)))}
    return out


def replay(log, plant: str = "ideal", scenario=None):
    """Replay ``log`` on ``plant``: ``(trace, residuals(log, trace))``. Raises DivergedError
    like any run."""
    from wmr import loop

    sc = replay_scenario(log, scenario)
    trace = loop.run(sc, plant, controller=Replay(log))
    return trace, residuals(log, trace)
