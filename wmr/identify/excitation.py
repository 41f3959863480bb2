"""Open-loop excitation for identification: a linear chirp or a Manchester-coded PRBS on the
forward and the turning channel at once, as a :class:`wmr.api.Controller`, and the named
scenarios ``identify-chirp`` and ``identify-prbs`` that run it (:data:`EXCITATION_SCENARIOS`).

**Why open loop.** In closed loop the torque is a function of the measured velocity, so the
measurement noise enters the regressor of the fit (the torque) and correlates with the
residual: least squares is biased, and its intervals mean nothing. Open loop, the torques are
known exactly and independent of the noise, which enters the fit only as white output noise
(:mod:`wmr.identify.reduced`). The price is drift: an open-loop robot integrates its torque.
Both signals are built so that the drift stays bounded:

* the **chirp** ``s(t) = cos(2 pi (f0 t + (f1 - f0) t^2 / (2 T)))`` starts at a cosine, whose
  integral (the velocity) is zero-mean, of amplitude ``A / (m 2 pi f)`` (at the default
  f0 = 0.5 Hz and 0.6 N m per wheel: 0.7 m/s and +-0.2 m on the 9 kg robot); the turning
  channel sweeps the other way (f1 down to f0) so that the two channels' signals are
  uncorrelated. After ``sweep_time`` the sweep starts again.
* the **PRBS** holds a seeded random sign for ``bit_time``, Manchester coded (+s for the first
  half of the bit, -s for the second): every bit's impulse is zero, so the velocity returns to
  its start after each bit (at most ``A bit_time / (2 m)``: 0.2 m/s at the defaults) and the
  position wanders only by a random walk of ``A bit_time^2 / (8 m)`` per bit.

The wheel torques are ``tau_r = a_f s_f + a_t s_t``, ``tau_l = a_f s_f - a_t s_t`` [N m]
(``a_f = forward``, ``a_t = turn``): ``a_f + a_t`` must stay within the actuator's limit at
rest, so that the motors apply exactly what is commanded (checked at reset; a DC motor's torque
also falls with speed: its applied torques are recorded and the fit uses those).
"""

from __future__ import annotations

import math

import numpy as np

from wmr import _validate as V
from wmr.api import Controller
from wmr.errors import ConfigError

SIGNALS = ("chirp", "prbs")
#: The controller kind a scenario names (a plug-in path into wmr itself: the built-in controller
#: registry takes no params table, and the excitation has several).
KIND = "wmr.identify.excitation:Excitation"
TWO_PI = 2.0 * math.pi
_BITS = 4096  # PRBS bits drawn at a time (more are drawn, rarely, for longer runs)


class Excitation(Controller):
    """Open-loop chirp or PRBS wheel torques (module docstring); ignores every measurement.

    Args:
        signal: ``"chirp"`` or ``"prbs"``.
        forward: Forward amplitude per wheel ``a_f`` [N m].
        turn: Turning amplitude per wheel ``a_t`` [N m].
        f0_hz, f1_hz: Chirp: the sweep's start and end frequencies [Hz] (0 < f0 < f1).
        sweep_time: Chirp: the duration of one sweep ``T`` [s].
        bit_time: PRBS: the duration of one bit [s], an even number of control steps.
        seed: PRBS: the seed of the bit sequence (the two channels draw independent bits).
    """

    name = "excitation"

    def __init__(
        self,
        signal: str = "chirp",
        forward: float = 0.6,
        turn: float = 0.6,
        f0_hz: float = 0.5,
        f1_hz: float = 3.0,
        sweep_time: float = 10.0,
        bit_time: float = 0.2,
        seed: int = 0,
    ):
        self.signal = V.choice("controller.params.signal", signal, SIGNALS)
        self.forward = V.nonnegative("controller.params.forward", forward)
        self.turn = V.nonnegative("controller.params.turn", turn)
        self.f0 = V.positive("controller.params.f0_hz", f0_hz)
        self.f1 = V.positive("controller.params.f1_hz", f1_hz)
        if self.f1 <= self.f0:
            raise ConfigError(
                f"controller.params.f1_hz: must exceed f0_hz = {self.f0} Hz, got {self.f1} Hz"
            )
        self.sweep_time = V.positive("controller.params.sweep_time", sweep_time)
        self.bit_time = V.positive("controller.params.bit_time", bit_time)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"controller.params.seed: expected an integer >= 0, got {seed!r}")
        self.seed = seed

    def reset(self, m) -> None:
        lo, hi = m.actuator.torque_range(0.0) if m.actuator is not None else (-math.inf, math.inf)
        peak = self.forward + self.turn
        if peak > min(hi, -lo):
            raise ConfigError(
                f"controller.params.forward: forward + turn = {peak:g} N m exceeds the "
                f"actuator's limit of {min(hi, -lo):g} N m at rest (the fit needs the "
                f"commanded torques applied)"
            )
        self._dt = m.dt
        spb = round(self.bit_time / m.dt)
        if spb < 2 or spb % 2 or abs(spb * m.dt - self.bit_time) > 1e-9 * self.bit_time:
            raise ConfigError(
                f"controller.params.bit_time: {self.bit_time} s must be an even number (>= 2) "
                f"of control steps of {m.dt} s (Manchester coding halves each bit)"
            )
        self._spb = spb
        self._rng = np.random.default_rng(self.seed)
        self._bits = np.empty((0, 2))
        # chirp phase coefficients [rad/s, rad/s^2]: forward sweeps f0 -> f1, turn f1 -> f0
        self._c1f = TWO_PI * self.f0
        self._c1t = TWO_PI * self.f1
        self._c2 = math.pi * (self.f1 - self.f0) / self.sweep_time
        self.compute = self._chirp if self.signal == "chirp" else self._prbs

    def compute(self, m) -> tuple[float, float]:  # replaced at reset by _chirp or _prbs
        raise RuntimeError("Excitation.compute before reset")

    def _chirp(self, m) -> tuple[float, float]:
        tau = math.fmod(m.t, self.sweep_time)
        c2 = self._c2 * tau * tau
        s_f = math.cos(self._c1f * tau + c2)
        s_t = math.cos(self._c1t * tau - c2)
        return self._wheels(s_f, s_t)

    def _prbs(self, m) -> tuple[float, float]:
        bit, within = divmod(m.step, self._spb)
        if bit >= len(self._bits):  # rare: _BITS bits at a time
            more = 2.0 * self._rng.integers(0, 2, size=(_BITS, 2)) - 1.0
            self._bits = np.concatenate([self._bits, more])
        sign = 1.0 if 2 * within < self._spb else -1.0
        b = self._bits[bit]
        return self._wheels(sign * float(b[0]), sign * float(b[1]))

    def _wheels(self, s_f: float, s_t: float) -> tuple[float, float]:
        f = self.forward * s_f
        t = self.turn * s_t
        return f + t, f - t

    def metadata(self) -> dict:
        return {
            "name": self.name,
            "signal": self.signal,
            "forward": self.forward,
            "turn": self.turn,
            **(
                {"f0_hz": self.f0, "f1_hz": self.f1, "sweep_time": self.sweep_time}
                if self.signal == "chirp"
                else {"bit_time": self.bit_time, "seed": self.seed}
            ),
        }


def excitation_scenario(name: str, signal: str, duration: float = 10.0, **changes):
    """A velocity-mode scenario at rest whose controller is :class:`Excitation` (``signal``),
    on the robot's 1.5 N m motors, with no disturbance; ``changes``: other Scenario fields
    (``robot``, ``noise``, ``nominal``, ...); ``params``: the excitation's."""
    from wmr.actuators import ActuatorSpec
    from wmr.scenario import Scenario
    from wmr.scenario.params import ControllerParams
    from wmr.scenario.references import VelocityReference

    params = {"signal": signal, **changes.pop("params", {})}
    what = (
        "a chirp 0.5 -> 3 Hz (turn 3 -> 0.5 Hz)"
        if signal == "chirp"
        else "a Manchester PRBS, 0.2 s bits"
    )
    return Scenario(
        name=name,
        mode="velocity",
        duration=duration,
        description=f"Identification: open-loop {what}, 0.6 N m per wheel and channel "
        f"(wmr identify).",
        reference=VelocityReference(v=0.0, omega=0.0),
        controller=ControllerParams(kind=KIND, params=params),
        actuator=ActuatorSpec(kind="torque", torque_limit=1.5),
        **changes,
    )


EXCITATION_SCENARIOS = {
    "identify-chirp": excitation_scenario("identify-chirp", "chirp"),
    "identify-prbs": excitation_scenario("identify-prbs", "prbs"),
}
