"""The plant interface the closed loop drives. The loop never knows which plant it has.

A plant owns its disturbance (disturbances enter through the plant) and exposes its latest
measurements as plain float attributes, refreshed by :meth:`Plant.reset` and
:meth:`Plant.step`, so that reading them on the hot path allocates nothing.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from wmr.actuators import Actuator, ActuatorSpec
from wmr.errors import ConfigError, DivergedError
from wmr.scenario.params import RobotParams

#: The state envelope of contact physics: a robot of this size outside it is numerical
#: garbage, not physics (docs/commands.md "When a run diverges"): forward speed of P [m/s]
#: and yaw rate [rad/s]. The ideal plant, pure mathematics, has a wider one (:class:`IdealPlant`).
SPEED_ENVELOPE = 100.0
YAW_RATE_ENVELOPE = 100.0


def physics_key(scenario, plant: str) -> dict:
    """What of ``scenario`` a plant of kind ``plant`` is built from (its physics): a plant may
    run another scenario only if these are equal (controller settings may differ)."""
    from dataclasses import replace

    key = {
        "robot": scenario.robot,
        "actuator": scenario.actuator,
        "disturbance": scenario.disturbances,
        "event": scenario.events,
        "control_dt": scenario.control_dt,
    }
    if plant == "mujoco":
        from wmr.model import ArenaSpec

        # path markers and the top camera are drawn, never collide: not physics
        visual = {"path": None, "top_camera": ArenaSpec().top_camera}
        key["mujoco"] = scenario.mujoco
        key["arena"] = replace(scenario.arena, **visual)
    return key


class Plant(ABC):
    """A differential-drive robot advanced one control step at a time.

    Its attributes, the measurements after the last reset or step::

        t: Simulation time [s].
        x, y, theta: Pose of the axle midpoint P [m, m, rad]; theta is continuous (unwrapped).
        v, omega: Forward velocity of P [m/s] and yaw rate [rad/s], as the controller measures
            them.
        wheel_speed_r, wheel_speed_l: Wheel rates as the encoders measure them [rad/s].
        d_v, d_w: The injected disturbance at time t [N, N m] (for scoring only).
        robot: The nominal reduced model the controller uses (m_v, m_w, r, R, d).
        actuator: The wheel actuators (:class:`wmr.actuators.Actuator`); :meth:`step` takes
            their inputs (``Actuator.drive``).
        scenario_name, scenario_key: The scenario the plant was built for and its physics
            (:func:`physics_key`); None for a plant built from parts.
        extra_signals: Names of plant-specific signals written by :meth:`record` (raw, per
            step) and :meth:`finalize` (derived, once after the run).
    """

    name: str = "plant"
    extra_signals: tuple[str, ...] = ()

    def __init__(
        self,
        robot: RobotParams,
        dt: float,
        events=(),
        actuator: ActuatorSpec | Actuator | None = None,
    ):
        self.robot = robot
        self.dt = dt
        if actuator is None:
            actuator = self.default_actuator()
        self.actuator = actuator.build() if isinstance(actuator, ActuatorSpec) else actuator
        self.scenario_name: str | None = None
        self.scenario_key: dict | None = None
        # Payload events as (control step index at or after the event time, mass [kg]), in
        # step order (stable: events of one step keep their order; they act together).
        self._events = sorted(
            ((int(math.ceil(e.time / dt - 1e-9)), float(e.mass)) for e in events),
            key=lambda ev: ev[0],
        )
        self._reset_events()  # payload: mass added by events so far [kg]
        for total in self.payload_after_steps():
            if robot.m_v + total <= 0.0:
                raise ConfigError(
                    f"event.mass: the payload events remove more than the robot's {robot.m_v} kg"
                )
        self.t = 0.0
        self.x = self.y = self.theta = 0.0
        self.v = self.omega = 0.0
        self.wheel_speed_r = self.wheel_speed_l = 0.0
        self.d_v = self.d_w = 0.0

    def default_actuator(self) -> ActuatorSpec:
        """The actuator of a plant built without one (an unlimited torque source)."""
        return ActuatorSpec(torque_limit=math.inf)

    def built_for(self, scenario) -> Plant:
        """Record that this plant was built for ``scenario`` (see :meth:`check_scenario`)."""
        self.scenario_name = scenario.name
        self.scenario_key = physics_key(scenario, self.name)
        return self

    def check_scenario(self, scenario) -> None:
        """ConfigError if this plant was built for a scenario whose physics differ from
        ``scenario``'s (robot, actuator, disturbances, events, control rate; on MuJoCo also
        the arena and options): it would run one scenario's controller on another's physics."""
        if self.scenario_key is None:
            return
        other = physics_key(scenario, self.name)
        differ = [k for k in self.scenario_key if self.scenario_key[k] != other[k]]
        if differ:
            raise ConfigError(
                f"plant: built for scenario {self.scenario_name!r}, whose {', '.join(differ)} "
                f"differ{'s' if len(differ) == 1 else ''} from those of {scenario.name!r}; "
                f"build a plant for it (wmr.plants.make_plant)"
            )

    def diverged(self, cause: str) -> DivergedError:
        """The error for a state that left the envelope at the current time."""
        return DivergedError(self.t, int(round(self.t / self.dt)), cause)

    def poll(self) -> None:
        """Called every few thousand control steps (not per step): raise DivergedError for
        trouble that is too costly to check every step (MuJoCo's warning counters)."""

    @abstractmethod
    def reset(self, pose: tuple[float, float, float], v: float, omega: float) -> None:
        """Place the robot at ``pose`` [m, m, rad] moving at ``v`` [m/s], ``omega`` [rad/s]."""

    @abstractmethod
    def step(self, u_r: float, u_l: float) -> None:
        """Hold the actuator inputs ``u_r, u_l`` over one control step and advance (for the
        torque actuator: the applied wheel torques [N m]). Raises DivergedError when the new
        state leaves the envelope (:data:`SPEED_ENVELOPE`, :data:`YAW_RATE_ENVELOPE`, or
        non-finite)."""

    def payload_after_steps(self) -> list[float]:
        """The payload [kg] after each control step that has events (for validation)."""
        totals: dict[int, float] = {}
        total = 0.0
        for step, mass in self._events:
            total += mass
            totals[step] = total
        return list(totals.values())

    def _due_events(self, k: int) -> None:
        """Apply every payload event due at control step ``k`` (called before stepping)."""
        while self._next_event != -1 and k >= self._next_event:
            mass = self._events[self._event_i][1]
            self.payload += mass
            self._add_mass(mass)
            self._event_i += 1
            self._next_event = (
                self._events[self._event_i][0] if self._event_i < len(self._events) else -1
            )

    def _add_mass(self, mass: float) -> None:
        """Set a point mass ``mass`` [kg] down at P (the plant's true inertia changes; the
        nominal :attr:`robot` the controller uses does not)."""
        raise ConfigError(f"event: the {self.name} plant does not support payload events")

    def _reset_events(self) -> None:
        self._event_i = 0
        self._next_event = self._events[0][0] if self._events else -1
        self.payload = 0.0

    def bind(self, arrays: dict[str, np.ndarray]) -> None:
        """Receive the preallocated trace arrays of :attr:`extra_signals` (called once); the
        plant writes them through memoryviews (cheaper item assignment on the hot path)."""
        self._extra = [memoryview(arrays[name]) for name in self.extra_signals]

    def finalize(self, arrays: dict[str, np.ndarray], n: int) -> None:
        """Fill derived plant signals from the ``n`` recorded samples (called once, at the end)."""

    def record(self, k: int, tau_r: float, tau_l: float) -> None:
        """Write the plant-specific signals at record index ``k``; ``tau_r, tau_l`` [N m] are
        the torques commanded for the coming step (no-op without extras)."""

    def close(self) -> None:
        """Release resources (renderers, files)."""

    def metadata(self) -> dict:
        """Plant description stored with the trace."""
        return {"plant": self.name}


def envelope_cause(
    v: float, omega: float, v_max: float = SPEED_ENVELOPE, w_max: float = YAW_RATE_ENVELOPE
) -> str:
    """Words for a (v, omega) outside the envelope ``(v_max, w_max)`` (non-finite included)."""
    if not (math.isfinite(v) and math.isfinite(omega)):
        return f"non-finite state (v = {v!r} m/s, omega = {omega!r} rad/s)"
    if abs(v) > v_max:
        return f"speed {v:.4g} m/s outside the +-{v_max:g} m/s envelope"
    return f"yaw rate {omega:.4g} rad/s outside the +-{w_max:g} rad/s envelope"
