"""The plant interface the closed loop drives. The loop never knows which plant it has.

A plant owns its disturbance (disturbances enter through the plant) and exposes its latest
measurements as plain float attributes, refreshed by :meth:`Plant.reset` and
:meth:`Plant.step`, so that reading them on the hot path allocates nothing.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import math

import numpy as np

from wmr.errors import ConfigError
from wmr.params import RobotParams


class Plant(ABC):
    """A differential-drive robot advanced one control step at a time.

    Attributes (measurements after the last reset/step):
        t: Simulation time [s].
        x, y, theta: Pose of the axle midpoint P [m, m, rad]; theta is continuous (unwrapped).
        v, omega: Forward velocity of P [m/s] and yaw rate [rad/s], as the controller measures
            them.
        d_v, d_w: The injected disturbance at time t [N, N m] (for scoring only).
        robot: The nominal reduced model the controller uses (m_v, m_w, r, R, d).
        extra_signals: Names of plant-specific signals written by :meth:`record` (raw, per
            step) and :meth:`finalize` (derived, once after the run).
    """

    name: str = "plant"
    extra_signals: tuple[str, ...] = ()

    def __init__(self, robot: RobotParams, dt: float, events=()):
        self.robot = robot
        self.dt = dt
        # Payload events as (control step index at or after the event time, mass [kg]), in
        # step order (stable: events of one step keep their order; they act together).
        self._events = sorted(((int(math.ceil(e.time / dt - 1e-9)), float(e.mass))
                               for e in events), key=lambda ev: ev[0])
        self._reset_events()  # payload: mass added by events so far [kg]
        for total in self.payload_after_steps():
            if robot.m_v + total <= 0.0:
                raise ConfigError(f"event.mass: the payload events remove more than the robot's "
                                  f"{robot.m_v} kg")
        self.t = 0.0
        self.x = self.y = self.theta = 0.0
        self.v = self.omega = 0.0
        self.d_v = self.d_w = 0.0

    @abstractmethod
    def reset(self, pose: tuple[float, float, float], v: float, omega: float) -> None:
        """Place the robot at ``pose`` [m, m, rad] moving at ``v`` [m/s], ``omega`` [rad/s]."""

    @abstractmethod
    def step(self, tau_r: float, tau_l: float) -> None:
        """Hold wheel torques ``tau_r, tau_l`` [N m] over one control step and advance."""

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
            self._next_event = (self._events[self._event_i][0]
                                if self._event_i < len(self._events) else -1)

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
