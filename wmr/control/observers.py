"""Disturbance observers for one channel of ``m e'' = tau - delta`` (docs/design.md "The velocity
loop and its observer").

Every observer sees only what eq. 22 allows: the applied generalized force ``tau`` [N or N m],
the velocity error ``e'`` [m/s or rad/s] and the nominal inertia ``m``; never ``e''``, never the
true ``delta``. All are discretized for a control loop that holds ``tau`` over each step of
``dt`` seconds and samples ``e'`` at the step boundaries, and every state is bounded for any run
length (no ``e^{mu t}`` weights as in the paper's eqs. 27-28).

Protocol per control step k: ``delta_hat = obs.estimate(de_k)``, compute ``tau_k``, then
``obs.update(tau_k, de_k)`` before the plant advances.

The key identity: over one step with ``tau_k`` held, ``m (e'_{k+1} - e'_k) = tau_k dt -
integral(delta)``, so the step-mean ``dbar_k = tau_k - m (e'_{k+1} - e'_k) / dt`` of the true
lumped disturbance is known exactly one step later, without differentiating anything.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from wmr import _validate as V
from wmr.api import Observer
from wmr.control.plugins import Registry, channel_params, thaw
from wmr.errors import ConfigError
from wmr.scenario.params import ObserverParams


class NoObserver(Observer):
    """``delta_hat = 0``: the plain PD loop of eq. 22 without disturbance compensation."""

    def reset(self, de0: float) -> None:
        pass

    def estimate(self, de: float) -> float:
        return 0.0

    def update(self, tau: float, de: float) -> None:
        pass

    def step(self, tau: float, de_prev: float, de: float) -> float:
        return 0.0


class FirstOrderDOB(Observer):
    """The paper's observer intent (eq. 24), realized: ``delta_hat = gamma / (s + gamma) delta``.

    Continuous xi-form: ``xi' = gamma (tau + gamma m e' - xi)``, ``delta_hat = xi - gamma m e'``.
    Discrete form, exact for the sampled loop: with ``a = exp(-gamma dt)`` and
    ``g = (1 - a) / dt`` (-> gamma as dt -> 0),

        xi_{k+1} = a xi_k + (1 - a) (tau_k + g m e'_k),    delta_hat_k = xi_k - g m e'_k,

    which is algebraically ``delta_hat_{k+1} = a delta_hat_k + (1 - a) dbar_k``: the ZOH-exact
    discretization of ``gamma / (s + gamma)`` applied to the exact step-mean ``dbar_k`` of the
    true disturbance (module docstring). ``0 < a < 1``, so xi stays bounded by the inputs.
    ``xi(0) = g m e'(0)`` makes ``delta_hat(0) = 0``: no initial kick.
    """

    def __init__(self, m: float, dt: float, gamma: float):
        super().__init__(m, dt)
        self.gamma = V.positive("observer.gamma", gamma)
        self.a = math.exp(-self.gamma * self.dt)
        self._one_minus_a = -math.expm1(-self.gamma * self.dt)  # 1 - a without cancellation
        self.g = self._one_minus_a / self.dt
        self._gm = self.g * self.m
        self.xi = 0.0

    def reset(self, de0: float) -> None:
        self.xi = self._gm * de0

    def estimate(self, de: float) -> float:
        return self.xi - self._gm * de

    def update(self, tau: float, de: float) -> None:
        self.xi = self.a * self.xi + self._one_minus_a * (tau + self._gm * de)

    def step(self, tau: float, de_prev: float, de: float) -> float:
        gm = self._gm
        xi = self.xi = self.a * self.xi + self._one_minus_a * (tau + gm * de_prev)
        return xi - gm * de


class TimeDelayEstimator(Observer):
    """Time-delay estimation: ``delta_hat_k = tau_{k-1} - m (e'_k - e'_{k-1}) / dt``.

    This is the paper's "exact" observer evaluated in discrete time (docs/design.md "The velocity
    loop and its observer"):
    the previous step's exact mean disturbance, i.e. the ``gamma -> inf`` limit of the DOB.
    Fast, but it differentiates ``e'``: measurement noise is amplified by ``m / dt``.
    """

    def __init__(self, m: float, dt: float):
        super().__init__(m, dt)
        self._m_over_dt = self.m / self.dt
        self._tau_prev = 0.0
        self._de_prev = 0.0
        self._started = False

    def reset(self, de0: float) -> None:
        self._tau_prev = 0.0
        self._de_prev = de0
        self._started = False

    def estimate(self, de: float) -> float:
        if not self._started:
            return 0.0
        return self._tau_prev - self._m_over_dt * (de - self._de_prev)

    def update(self, tau: float, de: float) -> None:
        self._tau_prev = tau
        self._de_prev = de
        self._started = True

    def step(self, tau: float, de_prev: float, de: float) -> float:
        self._tau_prev = tau
        self._de_prev = de_prev
        self._started = True
        return tau - self._m_over_dt * (de - de_prev)


class ExtendedStateObserver(Observer):
    """Linear extended-state observer (ESO, Han / Gao) with both poles at ``-bandwidth``.

    Model ``e'' = (tau - delta) / m`` with ``delta`` as an extra, constant-in-the-model state:

        z1' = (tau - z2) / m + l1 (e' - z1),    z2' = -m l2 (e' - z1),    delta_hat = z2

    ``l1 = 2 w_o``, ``l2 = w_o^2``: error dynamics ``s^2 + l1 s + l2 = (s + w_o)^2``, and with
    ``m e'' = tau - delta`` the estimate is ``delta_hat = w_o^2 / (s + w_o)^2 delta`` (a
    second-order low-pass: ``(s + l1)(e' - z1) = (z2 - delta) / m``, ``s z2 = -m l2 (e' - z1)``).
    Discretized exactly for inputs ``(tau, e')`` held over the step (matrix exponential,
    computed once).
    """

    def __init__(self, m: float, dt: float, bandwidth: float):
        super().__init__(m, dt)
        wo = self.bandwidth = V.positive("observer.eso_bandwidth", bandwidth)
        l1, l2 = 2.0 * wo, wo * wo
        a = np.array([[-l1, -1.0 / self.m], [self.m * l2, 0.0]])
        b = np.array([[1.0 / self.m, l1], [0.0, -self.m * l2]])
        big = np.zeros((4, 4))
        big[:2, :2] = a
        big[:2, 2:] = b
        phi = expm(big * self.dt)
        # Plain floats: the update is scalar math on the hot path.
        (self._a11, self._a12), (self._a21, self._a22) = phi[:2, :2].tolist()
        (self._b11, self._b12), (self._b21, self._b22) = phi[:2, 2:].tolist()
        self.z1 = 0.0
        self.z2 = 0.0

    def reset(self, de0: float) -> None:
        self.z1 = de0
        self.z2 = 0.0

    def estimate(self, de: float) -> float:
        return self.z2

    def update(self, tau: float, de: float) -> None:
        z1, z2 = self.z1, self.z2
        self.z1 = self._a11 * z1 + self._a12 * z2 + self._b11 * tau + self._b12 * de
        self.z2 = self._a21 * z1 + self._a22 * z2 + self._b21 * tau + self._b22 * de


def fused_step(observer):
    """``observer.step(tau, de_prev, de)``, or update-then-estimate for a plug-in without it."""
    step = getattr(observer, "step", None)
    if step is not None:
        return step
    update, estimate = observer.update, observer.estimate

    def fused(tau: float, de_prev: float, de: float) -> float:
        update(tau, de_prev)
        return estimate(de)

    return fused


#: Observers by ``observer.kind``: the built-ins below and ``"package.module:ClassName"``
#: plug-ins, each built as ``factory(m=..., dt=..., **params)`` for one channel.
OBSERVERS = Registry("observer.kind", {"reset": 1, "estimate": 1, "update": 2})
OBSERVERS.register("dob", FirstOrderDOB)
OBSERVERS.register("none", NoObserver)
OBSERVERS.register("tde", TimeDelayEstimator)
OBSERVERS.register("eso", ExtendedStateObserver)

# Which ObserverParams field feeds which constructor argument of a built-in (per channel).
_BUILTIN_PARAMS = {"dob": {"gamma": "gamma"}, "eso": {"bandwidth": "eso_bandwidth"}}


def observer_kwargs(params: ObserverParams, channel: int) -> dict:
    """Constructor arguments (besides m, dt) of ``params.kind`` for channel ``channel``."""
    if params.kind in OBSERVERS.names:
        return {
            arg: getattr(params, src)[channel]
            for arg, src in _BUILTIN_PARAMS.get(params.kind, {}).items()
        }
    return channel_params(thaw(params.params), channel)


def make_observer(params: ObserverParams, channel: int, m: float, dt: float, path=()) -> Observer:
    """The observer ``params.kind`` for channel index ``channel`` (0 = v, 1 = omega), a
    built-in or a plug-in (imported from ``sys.path`` and ``path``)."""
    ch = ("v", "omega")[channel]
    return OBSERVERS.build(
        params.kind,
        {"m": m, "dt": dt, **observer_kwargs(params, channel)},
        path,
        label=f" ({ch} channel)",
    )


def estimate_transfer(
    kind: str, s: complex, *, gamma: float = 1.0, eso_bandwidth: float = 1.0, dt: float = 0.0
) -> complex:
    """``H(s) = delta_hat / delta`` of the continuous-time observers (rejection-study curves).

    dob: ``gamma / (s + gamma)``; eso: ``w_o^2 / (s + w_o)^2``; none: 0; tde: the previous
    step's mean, ``exp(-s dt / 2) (1 - exp(-s dt)) / (s dt)`` (-> 1 as dt -> 0): one step behind
    the current step's mean, against which the sampled loop's estimation error is measured.
    The velocity error then follows ``|e'| / |delta| = |s (1 - H) / (m s^2 + kd s + kp)|``.
    """
    if kind == "dob":
        return gamma / (s + gamma)
    if kind == "eso":
        return eso_bandwidth**2 / (s + eso_bandwidth) ** 2
    if kind == "none":
        return 0.0 * s
    if kind == "tde":
        if dt <= 0.0:
            raise ConfigError("control_dt: time-delay estimation needs dt > 0")
        return np.exp(-0.5 * s * dt) * (1.0 - np.exp(-s * dt)) / (s * dt)
    raise ConfigError(
        f"observer.kind: {kind!r} has no analytic transfer function (built-ins: "
        f"{', '.join(OBSERVERS.names)})"
    )


def dob_error_amplitude(amplitude: float, w: float, gamma: float) -> float:
    """Steady amplitude of ``delta - delta_hat`` for ``delta = A sin(w t)`` (continuous DOB):
    ``|s / (s + gamma)| A = A w / sqrt(w^2 + gamma^2)`` [same unit as A]."""
    return amplitude * w / math.hypot(w, gamma)
