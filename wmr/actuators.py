"""The wheel actuators: one model, applied identically by both plants (scenario ``[actuator]``).

Every control step the controller commands wheel torques ``tau_r, tau_l`` [N m]; the
actuator turns a command into its *input* (what the plant holds over the step) and the torque
it *applies* at the start of the step, given the wheel speed [rad/s]::

    u_r, u_l, applied_r, applied_l = actuator.drive(tau_r, tau_l, w_r, w_l)

* ``kind = "torque"``: an ideal torque source limited to ``+-torque_limit`` per wheel (``inf``
  allowed): ``u = applied = clip(tau, -limit, limit)``. On MuJoCo it is the ``motor``
  actuators' ``ctrlrange``; on the ideal plant the clipped torque is held over the step.

The controller learns what was applied through :meth:`wmr.api.Controller.applied`, and may ask
``actuator.torque_range(wheel_speed)`` for the achievable torques at a wheel speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wmr import _validate as V
from wmr.errors import ConfigError

KINDS = ("torque",)
INF = math.inf


@dataclass(frozen=True)
class ActuatorSpec:
    """The wheel motors (both wheels alike).

    Attributes:
        kind: ``"torque"`` (ideal torque source with a limit).
        torque_limit: Largest torque magnitude per wheel [N m] (> 0; ``inf``: unlimited).
    """

    kind: str = "torque"
    torque_limit: float = 1.5

    def __post_init__(self) -> None:
        V.choice("actuator.kind", self.kind, KINDS)
        lim = self.torque_limit
        if isinstance(lim, bool) or not isinstance(lim, (int, float)) or math.isnan(lim):
            raise ConfigError(f"actuator.torque_limit: expected a number > 0 (or inf), got {lim!r}")
        lim = float(lim)
        if not lim > 0.0:
            raise ConfigError(f"actuator.torque_limit: must be > 0 (inf: unlimited), got {lim!r}")
        object.__setattr__(self, "torque_limit", lim)

    @property
    def limited(self) -> bool:
        return math.isfinite(self.torque_limit)

    def build(self) -> "Actuator":
        return Actuator(self)


class Actuator:
    """The runtime model of :class:`ActuatorSpec` (what the plants and controllers call)."""

    def __init__(self, spec: ActuatorSpec):
        self.spec = spec
        self.kind = spec.kind
        hi = spec.torque_limit
        lo = -hi

        def drive(tau_r: float, tau_l: float, w_r: float, w_l: float):
            a_r = hi if tau_r > hi else (lo if tau_r < lo else tau_r)
            a_l = hi if tau_l > hi else (lo if tau_l < lo else tau_l)
            return a_r, a_l, a_r, a_l

        #: ``(tau_r, tau_l, w_r, w_l) -> (u_r, u_l, applied_r, applied_l)`` (hot path).
        self.drive = drive
        self._range = (lo, hi)

    def torque_range(self, wheel_speed: float = 0.0) -> tuple[float, float]:
        """``(lo, hi)`` [N m]: the torques one wheel can apply at ``wheel_speed`` [rad/s]."""
        return self._range

    def metadata(self) -> dict:
        lim = self.spec.torque_limit
        return {"kind": self.kind, "torque_limit": lim if math.isfinite(lim) else "inf"}
