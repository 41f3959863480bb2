"""Will the built-in controller's loop work? The sampled closed loop's state matrix, per channel.

Each channel of the paper controller (eq. 22, :mod:`wmr.control.paper_controller`) on the reduced
model is a linear sampled-data loop as long as no torque limit binds: with ``e' = v - v_d``
[m/s or rad/s], its trapezoidal integral ``e`` [m or rad], the observer's state ``x`` and
``g`` the plant's velocity gain per step (below), control step k does

    tau_k      = delta_hat_k - kp e_k - kd e'_k,     delta_hat_k = C x_k + D_e e'_k
    e'_{k+1}   = e'_k + g tau_k                      (the true plant, the torque held)
    e_{k+1}    = e_k + dt/2 (e'_k + e'_{k+1})        (as the controller integrates it)
    x_{k+1}    = A x_k + B_tau tau_k + B_e e'_k      (the observer's exact discretization)

with the observer ``(A, B, C, D)`` built from its implementation by
:func:`wmr.analysis.responses._observer_matrices` (none: no state; dob: ``xi``; tde: the previous
``tau`` and ``e'``; eso: ``z1, z2``), all of them on the *nominal* inertia the controller was
given. So ``s_{k+1} = Phi s_k`` for ``s = [e', e, x]`` (:func:`state_matrix`). The reference,
the disturbance and measurement noise enter as inputs: they cannot change ``Phi``. With
``kp = 0`` the integral is recorded, not fed back: it is left out (its eigenvalue 1 would
say nothing about the loop).

The true plant, discretized exactly for the torque held over the step (``m_true`` the true
inertia, which may differ from the nominal one): a torque source gives ``g = dt / m_true``; a
DC motor (``[actuator] kind = "dc"``), whose driver feeds the back-EMF forward at the sampled
wheel speed and whose voltage is then held, gives ``m x' = tau + b x_k - b x`` over the step
(:mod:`wmr.plants.ideal`), so ``x_{k+1} = x_k + phi_1 tau_k / m_true`` with ``phi_1 = (1 -
exp(-a dt)) / a``, ``a = b / m_true`` (:func:`plant_gain`): the back-EMF only lowers the gain.

The loop is predicted to work when the spectral radius ``rho`` of ``Phi`` is below 1
(:func:`verdict`, margin :data:`MARGIN`). What the prediction does not cover: a torque limit
that binds (the loop is then nonlinear; the saturation-aware variants are identical to eq. 22
while nothing binds, so the same ``Phi`` holds for them), the trajectory mode's kinematic law
(a nonlinear outer loop through the pose; ``Phi`` is its inner velocity loop), payload events
(``Phi`` is at the start's inertia), and on MuJoCo everything the reduced model does not
explain. A plug-in controller or observer has no matrix: :func:`predict` returns None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmr import _validate as V

CHANNELS = ("v", "omega")

#: ``|rho - 1| <= MARGIN`` is *marginal*, ``rho > 1 + MARGIN`` *unstable*. Why 1e-9: the
#: eigenvalues of these 2- to 4-state matrices are computed to ~1e-13 (tests/test_stability.py
#: holds them to 1e-12 against closed forms), so the band is far outside rounding; and a loop at
#: ``rho = 1 + 1e-9`` grows by ``exp(n 1e-9)``, under 0.1 % over a million steps (17 min at
#: 1 kHz): a growth no run can show, as good as marginal.
MARGIN = 1e-9

# Which scenario fields shape each built-in observer's matrices (named in the warning).
_OBSERVER_FIELDS = {
    "none": "no observer",
    "dob": "observer.gamma",
    "tde": "observer tde",
    "eso": "observer.eso_bandwidth",
}


def plant_gain(m_true: float, dt: float, damping: float = 0.0) -> float:
    """``g`` [1/kg or 1/(kg m^2)]: the velocity change per unit torque held over one step of
    ``dt`` [s] on a channel of true inertia ``m_true`` [kg or kg m^2]: ``dt / m_true`` for a
    torque source, ``phi_1 / m_true`` for a DC motor of back-EMF ``damping`` b [N s/m or
    N m s/rad] (module docstring)."""
    if damping == 0.0:
        return dt / m_true
    from wmr.plants.damped import phis

    return phis(damping / m_true, dt)[1] / m_true


def state_matrix(
    kp: float,
    kd: float,
    m_nominal: float,
    m_true: float,
    dt: float,
    observer: str = "dob",
    *,
    gamma: float = 8.0,
    eso_bandwidth: float = 40.0,
    damping: float = 0.0,
    torque_gain: float = 1.0,
    delay_steps: int = 0,
) -> np.ndarray:
    """``Phi`` of one channel's sampled closed loop, ``s_{k+1} = Phi s_k``, ``s = [e', e,
    observer states...]`` (``e`` left out when ``kp = 0``; module docstring).

    Args:
        kp, kd: The channel's gains [N/m, N s/m or N m/rad, N m s/rad].
        m_nominal: The inertia the controller and its observer are built on [kg or kg m^2].
        m_true: The plant's inertia [kg or kg m^2].
        dt: The control step [s].
        observer: A built-in ``observer.kind`` (none, dob, tde, eso).
        gamma, eso_bandwidth: The DOB's and the ESO's bandwidth [rad/s].
        damping: The DC motor's back-EMF damping of the channel [N s/m or N m s/rad] (0: a
            torque source).
        torque_gain: The channel force the robot receives per unit the controller commands
            [-]: 1 unless the controller's wheel-torque map is built on a wrong wheel radius
            or track (:func:`torque_gains`).
        delay_steps: The actuator's delay K in control steps (``[actuator] delay``): the
            plant receives ``tau_{k-K}`` while the controller and its observer go on with
            ``tau_k`` (they do not know it). The state gains the K commands in flight,
            ``[..., tau_{k-1}, ..., tau_{k-K}]``, and the plant's input column moves to the
            oldest of them.
    """
    from wmr.analysis.responses import _observer_matrices

    if observer == "none":  # _observer_matrices' placeholder state (always 0) is left out
        a_o, b_o, c_o, d_o = np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.zeros((1, 2))
    else:
        a_o, b_o, c_o, d_o = _observer_matrices(observer, m_nominal, dt, gamma, eso_bandwidth)
    g = torque_gain * plant_gain(m_true, dt, damping)
    n = a_o.shape[0]
    # open loop (tau = 0) and the torque's input column, over s = [e', e, x]
    phi0 = np.zeros((2 + n, 2 + n))
    phi0[0, 0] = 1.0
    phi0[1, 0] = dt
    phi0[1, 1] = 1.0
    phi0[2:, 0] = b_o[:, 1]
    phi0[2:, 2:] = a_o
    b_tau = np.concatenate(([g, 0.5 * dt * g], b_o[:, 0]))
    # tau_k = K s_k: eq. 22 with delta_hat = C x + D_e e' (D's tau column is zero for all four)
    k_row = np.concatenate(([d_o[0, 1] - kd, -kp], c_o[0]))
    if delay_steps:
        # s = [e', e, x, u_1..u_K], u_i = tau_{k-i}: the plant is driven by u_K, the
        # observer by tau_k, and tau_k enters u_1 (a shift register)
        kk = int(delay_steps)
        size = 2 + n + kk
        big0 = np.zeros((size, size))
        big0[: 2 + n, : 2 + n] = phi0
        big0[:2, 1 + n + kk] = b_tau[:2]
        for i in range(1, kk):
            big0[2 + n + i, 1 + n + i] = 1.0
        b_now = np.zeros(size)
        b_now[2 : 2 + n] = b_tau[2:]
        b_now[2 + n] = 1.0
        phi = big0 + np.outer(b_now, np.concatenate((k_row, np.zeros(kk))))
    else:
        phi = phi0 + np.outer(b_tau, k_row)
    if kp == 0.0:
        keep = [0, *range(2, phi.shape[0])]
        phi = phi[np.ix_(keep, keep)]
    return phi


def torque_gains(nominal, true) -> tuple[float, float]:
    """Per channel, the force the ``true`` robot receives per unit of channel force the
    controller commands through its wheel-torque map built on ``nominal``'s r and R
    (:func:`wmr.dynamics.channel_to_wheel` then :func:`wmr.dynamics.wheel_to_channel`):
    ``r_n / r`` on v and ``(r_n / r) (R / R_n)`` on omega [-]."""
    return nominal.r / true.r, (nominal.r / true.r) * (true.R / nominal.R)


def spectral_radius(phi: np.ndarray) -> float:
    """``max |eig(phi)|``; ``inf`` when the matrix or its eigenvalues overflow."""
    with np.errstate(all="ignore"):
        if not np.all(np.isfinite(phi)):
            return math.inf
        rho = float(np.max(np.abs(np.linalg.eigvals(phi))))
    return rho if math.isfinite(rho) else math.inf


def verdict(rho: float) -> str:
    """``"stable"`` (``rho < 1 - MARGIN``), ``"marginal"`` or ``"unstable"`` (``rho > 1 +
    MARGIN``): :data:`MARGIN`."""
    if rho > 1.0 + MARGIN:
        return "unstable"
    if rho >= 1.0 - MARGIN:
        return "marginal"
    return "stable"


@dataclass(frozen=True)
class Prediction:
    """The predicted stability of a scenario's sampled loop, per channel ``(v, omega)``.

    Attributes:
        spectral_radius: ``rho`` of each channel's :func:`state_matrix` [-] (``inf``: it
            overflowed).
        control_dt: The control step it was computed for [s].
        observer: The built-in ``observer.kind``.
    """

    spectral_radius: tuple[float, float]
    control_dt: float
    observer: str

    def __post_init__(self) -> None:
        radii = tuple(float(r) for r in self.spectral_radius)
        if len(radii) != 2 or not all(r >= 0.0 for r in radii):  # inf allowed, NaN not
            raise ValueError(f"spectral_radius: expected two numbers >= 0, got {radii!r}")
        object.__setattr__(self, "spectral_radius", radii)
        V.positive("control_dt", self.control_dt)
        V.choice("observer", self.observer, tuple(_OBSERVER_FIELDS))

    @property
    def verdicts(self) -> tuple[str, str]:
        return tuple(verdict(rho) for rho in self.spectral_radius)

    @property
    def stable(self) -> bool:
        """Both channels stable (a marginal channel is not)."""
        return all(v == "stable" for v in self.verdicts)

    def record(self) -> dict:
        """For metrics.json and the trace's metadata (JSON: an overflowed ``rho`` as
        ``"inf"``, as the actuator's metadata writes an unlimited torque)."""
        return {
            "spectral_radius": {
                ch: rho if math.isfinite(rho) else "inf"
                for ch, rho in zip(CHANNELS, self.spectral_radius, strict=True)
            },
            "verdict": dict(zip(CHANNELS, self.verdicts, strict=True)),
            "stable": self.stable,
        }

    def warning(self) -> str | None:
        """The one line said before a run that is not predicted stable (None when it is)."""
        from wmr.outputs.report import fmt

        parts, said = [], None
        for ch, rho, v in zip(CHANNELS, self.spectral_radius, self.verdicts, strict=True):
            if v == "stable":
                continue
            word = "unstable" if v == "unstable" else "marginally stable"
            # "unstable on the v channel (..) and the omega channel (..)": the word once
            parts.append(
                f"{'' if word == said else word + ' '}on the {ch} channel "
                f"(spectral radius {fmt(rho)})"
            )
            said = word
        if not parts:
            return None
        return (
            f"controller: sampled loop {' and '.join(parts)} at control_dt = "
            f"{self.control_dt:g} s (controller.kp, controller.kd, "
            f"{_OBSERVER_FIELDS[self.observer]}); running anyway"
        )


def predict(scenario, nominal, true=None, actuator=None) -> Prediction | None:
    """The :class:`Prediction` of ``scenario``'s paper controller built on the ``nominal``
    :class:`~wmr.scenario.params.RobotParams` (its ``m_v``, ``m_w``) driving the ``true`` robot
    (default: the nominal one, as today's plants are) through ``actuator`` (an
    :class:`~wmr.actuators.ActuatorSpec`; default: the scenario's). None when it cannot be
    analysed: a plug-in controller or observer (no matrix to build)."""
    from wmr.control.observers import OBSERVERS

    sc = scenario
    kind = sc.observer.kind
    # the paper's controller only: a baseline's or a plug-in's loop is not eq. 22's matrix
    if sc.controller.kind != "paper" or kind not in OBSERVERS.names:
        return None
    true = nominal if true is None else true
    actuator = sc.actuator if actuator is None else actuator
    damping = actuator.channel_damping(true.r, true.R)
    gains = torque_gains(nominal, true)
    radii = tuple(
        spectral_radius(
            state_matrix(
                sc.gains.kp[i],
                sc.gains.kd[i],
                nominal.inertia[i],
                true.inertia[i],
                sc.control_dt,
                kind,
                gamma=sc.observer.gamma[i],
                eso_bandwidth=sc.observer.eso_bandwidth[i],
                damping=damping[i],
                torque_gain=gains[i],
                delay_steps=actuator.delay_steps(sc.control_dt),
            )
        )
        for i in range(2)
    )
    return Prediction(radii, sc.control_dt, kind)
