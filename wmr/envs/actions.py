"""How an agent's action becomes wheel torques, and how often it is sent: the action box, the
normalized-action scale and the action repeat of the environments (:mod:`wmr.envs.core`) and of
the learned-policy controller (:mod:`wmr.baselines.policy`), which must agree with the
environment its policy was trained on.

* The box ``[low, high]`` [N m] per wheel is the actuator's torque range at rest
  (``Actuator.torque_range(0)``), or ``+-UNLIMITED_TORQUE_BOX`` for an unlimited torque source;
  it is fixed when the environment is built (Gymnasium's vector environments need spaces that
  never change), whatever an episode's scenario keys do to the actuator.
* ``normalized``: the agent sends ``a`` in ``[-1, 1]`` per wheel and the wheel torque is
  ``a * scale`` [N m] (one multiplication in float64: exact), ``scale`` the box's ``high`` or,
  for an unlimited torque source (whose box is arbitrary), the ``action_scale`` given. The
  normalized space is float32 (what Stable-Baselines3 recommends, and its policies' output;
  -1 and 1 are exact), the torque box float64 (its bounds are the actuator's to the last bit:
  a DC motor's stall torque is not a float32).
* ``repeat``: each action is held over that many control steps (the agent acts at
  ``1 / (repeat * control_dt)`` [Hz] while the loop runs at ``1 / control_dt``).

Actions beyond the box reach the actuator, which clips to its own limit (an episode's, if its
scenario keys changed it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmr import _validate as V
from wmr.errors import ConfigError

#: The action box [N m] per wheel of a scenario with an unlimited torque source (the paper
#: presets): the paper's largest steady torques are ~2 N m; larger values are still applied.
UNLIMITED_TORQUE_BOX = 10.0


@dataclass(frozen=True)
class ActionSpec:
    """The agent's action: box, units and repeat (module docstring).

    Attributes:
        low, high: The torque box [N m] per wheel (the actuator's range at rest).
        repeat: Control steps each action is held over (an integer >= 1).
        normalized: Actions in ``[-1, 1]``, scaled by ``scale``.
        scale: [N m] per unit of a normalized action (1.0 when not normalized).
        field: The prefix of the option names in messages (``""`` for the environments'
            keyword arguments, ``"controller.params."`` for the policy controller).
    """

    low: float
    high: float
    repeat: int = 1
    normalized: bool = False
    scale: float = 1.0
    field: str = ""

    def __post_init__(self) -> None:
        f = self.field
        r = self.repeat
        if isinstance(r, bool) or not isinstance(r, int) or r < 1:
            raise ConfigError(f"{f}action_repeat: must be an integer >= 1, got {V.show(r)}")
        if not isinstance(self.normalized, bool):
            shown = V.show(self.normalized)
            raise ConfigError(f"{f}normalized: must be true or false, got {shown}")
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ConfigError(f"action: the box [{self.low!r}, {self.high!r}] N m is not finite")
        # V.positive: a finite real number > 0 (an unlimited scale would make actions infinite)
        object.__setattr__(self, "scale", float(V.positive(f"{f}action_scale", self.scale)))

    @property
    def box(self) -> tuple[float, float]:
        """The agent's box: ``(-1, 1)`` normalized, else ``(low, high)`` [N m]."""
        return (-1.0, 1.0) if self.normalized else (self.low, self.high)

    @property
    def dtype(self) -> type:
        """The space's dtype: float32 normalized, float64 in torque units."""
        return np.float32 if self.normalized else np.float64

    @property
    def unit(self) -> str:
        """The unit of an action's entries, for messages."""
        return f"[1] (x {self.scale:g} N m)" if self.normalized else "[N m]"

    def torques(self, a_r: float, a_l: float) -> tuple[float, float]:
        """The wheel torques [N m] of the action ``(a_r, a_l)`` (floats)."""
        if self.normalized:
            return a_r * self.scale, a_l * self.scale
        return a_r, a_l


def action_spec(
    actuator,
    *,
    action_repeat: int = 1,
    normalized: bool = False,
    action_scale: float | None = None,
    field: str = "",
) -> ActionSpec:
    """The :class:`ActionSpec` of an :class:`~wmr.actuators.Actuator` (its range at rest; a
    normalized action of an unlimited torque source needs ``action_scale`` [N m])."""
    lo, hi = actuator.torque_range(0.0)
    limited = math.isfinite(lo) and math.isfinite(hi)
    if not limited:
        lo, hi = -UNLIMITED_TORQUE_BOX, UNLIMITED_TORQUE_BOX
    if action_scale is not None and normalized is not True:
        raise ConfigError(
            f"{field}action_scale: scales normalized actions only; set {field}normalized = true "
            f"or drop {field}action_scale"
        )
    if normalized is True and action_scale is None:
        if not limited:
            raise ConfigError(
                f"{field}action_scale: normalized actions need a finite torque scale [N m], and "
                f"the actuator has no torque limit (actuator.torque_limit = inf); give "
                f"{field}action_scale"
            )
        action_scale = hi
    return ActionSpec(
        lo,
        hi,
        repeat=action_repeat,
        normalized=normalized,
        scale=1.0 if action_scale is None else action_scale,
        field=field,
    )
