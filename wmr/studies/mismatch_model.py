"""The analytic prediction of the mismatch study's sampled loop (:mod:`wmr.studies.mismatch`).

The controller believes a wrong inertia (``[nominal]``) while the plant is the true robot. The
prediction is the channel's sampled closed loop (:func:`wmr.analysis.stability.state_matrix`: true
plant, nominal-model observer and eq. 22 at ``dt``), ``s_{k+1} = Phi s_k + b_d dbar_k`` with
``s = [e', e, x]`` and the disturbance's input column, from the ideal plant's exact step
``m_true (e'_{k+1} - e'_k) = dt (tau_k - dbar_k)`` (``dbar_k`` the disturbance's mean over the
step) and the trapezoidal integral ``e_{k+1} = e_k + dt/2 (e'_k + e'_{k+1})``::

    b_d = -[dt / m_true, dt^2 / (2 m_true), 0, ..., 0]

(the observer sees only the torque it commanded and the measured ``e'``: no disturbance
enters it directly). From this:

* the spectral radius ``rho`` of ``Phi`` (stable below 1, :func:`wmr.analysis.stability.verdict`),
  and the ratios nominal/true where it crosses 1 (:func:`predicted_boundaries`);
* the steady ripple: for ``d = A sin(w t + phi)`` the step-mean is ``dbar_k = Im(A e^{j(w t_k
  + phi)} (z - 1) / (j w dt))`` with ``z = e^{j w dt}``, so the amplitude of ``e'`` is ``A
  |e_1^T (z I - Phi)^{-1} b_d (z - 1) / (j w dt)|`` (:func:`predicted_ripple`; none for an
  unstable loop: it has no steady state);
* ``e'_k`` of the same loop iterated from the run's initial state (``e'_0 = v_0 - v_d``,
  ``e_0 = 0``, the observer as its ``reset(e'_0)`` leaves it) with the run's ``dbar_k``
  (:func:`predicted_errors`; the study measures it like its runs).

The prediction holds while no torque limit binds (the loop is then nonlinear).
"""

from __future__ import annotations

import math

import numpy as np

CHANNELS = ("v", "omega")
_CH_INDEX = {"v": 0, "omega": 1}
#: The base preset of every run.
BASE_PRESET = "tuned-velocity"
_DT = 0.001  # [s] the base preset's control step (tests/test_mismatch_study.py checks it)


def true_robot():
    """The true robot of every run (the base preset's compiled reduced model)."""
    from wmr.plants import nominal_robot
    from wmr.scenario import presets

    return nominal_robot(presets.get(BASE_PRESET).robot)


def channel_disturbance(sc, channel: str) -> tuple[float, float, float]:
    """``(amplitude [N or N m], frequency [Hz], phase [rad])`` of ``sc``'s sinusoid on
    ``channel``."""
    (d,) = [d for d in sc.disturbances if d.channel == channel]
    return float(d.amplitude), float(d.frequency_hz), math.radians(d.phase_deg)


# --- the loop -------------------------------------------------------------------------------


def loop_matrices(sc, channel: str, true=None) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, b_d)`` of ``sc``'s ``channel`` (module docstring) on the ``true`` robot."""
    from wmr.analysis.stability import state_matrix

    true = true_robot() if true is None else true
    i = _CH_INDEX[channel]
    m_t = true.inertia[i]
    m_n = sc.nominal.of(true).inertia[i]
    dt = sc.control_dt
    phi = state_matrix(
        sc.gains.kp[i],
        sc.gains.kd[i],
        m_n,
        m_t,
        dt,
        sc.observer.kind,
        gamma=sc.observer.gamma[i],
        eso_bandwidth=sc.observer.eso_bandwidth[i],
    )
    b_d = np.zeros(phi.shape[0])
    b_d[0] = -dt / m_t
    b_d[1] = -0.5 * dt * dt / m_t  # the trapezoid's half of the e' increment
    return phi, b_d


def predicted_ripple(sc, channel: str, true=None) -> float | None:
    """Steady amplitude of ``e'`` at the channel's disturbance frequency [m/s or rad/s]
    (module docstring); None when the loop is not stable (no steady state)."""
    from wmr.analysis.stability import spectral_radius

    phi, b_d = loop_matrices(sc, channel, true)
    if spectral_radius(phi) >= 1.0:
        return None
    amp, f, _ = channel_disturbance(sc, channel)
    wdt = 2.0 * math.pi * f * sc.control_dt
    z = complex(math.cos(wdt), math.sin(wdt))
    x = np.linalg.solve(z * np.eye(phi.shape[0]) - phi, b_d.astype(complex))
    return float(amp * abs(x[0] * (z - 1.0) / (1j * wdt)))


def _observer_state(sc, channel: str, m_n: float, de0: float) -> list[float]:
    """The observer's state vector (in :func:`wmr.analysis.responses._observer_matrices`' order) as
    its ``reset(de0)`` leaves it."""
    from wmr.control.observers import make_observer

    i = _CH_INDEX[channel]
    o = make_observer(sc.observer, i, m_n, sc.control_dt)
    o.reset(de0)
    return _OBSERVER_STATE[sc.observer.kind](o)


_OBSERVER_STATE = {
    "none": lambda o: [],
    "dob": lambda o: [o.xi],
    "tde": lambda o: [o._tau_prev, o._de_prev],
    "eso": lambda o: [o.z1, o.z2],
}


def step_means(sc, channel: str, n: int) -> np.ndarray:
    """``dbar_k``, k < ``n``: the mean of the channel's sinusoid over each control step [N or
    N m] (closed form)."""
    amp, f, ph = channel_disturbance(sc, channel)
    if amp == 0.0:
        return np.zeros(n)
    w, dt = 2.0 * math.pi * f, sc.control_dt
    t = np.arange(n + 1) * dt
    c = np.cos(w * t + ph)
    return amp * (c[:-1] - c[1:]) / (w * dt)


def predicted_errors(sc, channel: str, true=None) -> np.ndarray:
    """``e'_k`` [m/s or rad/s] of the channel's linear sampled loop from the run's initial
    state, one per record of the run (``record_every = 1``); overflowing values are inf."""
    true = true_robot() if true is None else true
    phi, b_d = loop_matrices(sc, channel, true)
    i = _CH_INDEX[channel]
    de0 = (sc.initial.v, sc.initial.omega)[i] - (sc.reference.v, sc.reference.omega)[i]
    s = np.array([de0, 0.0, *_observer_state(sc, channel, sc.nominal.of(true).inertia[i], de0)])
    n = sc.steps
    dbar = step_means(sc, channel, n)
    out = np.empty(n + 1)
    out[0] = s[0]
    with np.errstate(all="ignore"):
        for k in range(n):
            s = phi @ s + b_d * dbar[k]
            out[k + 1] = s[0]
    out[~np.isfinite(out)] = math.inf
    return out


# --- the stability boundary -----------------------------------------------------------------


def _rho(kind: str, channel: str, ratio: float, true) -> float:
    """The spectral radius of :func:`wmr.studies.mismatch.mismatch_scenario`'s loop at
    ``ratio`` (built directly: the boundary search evaluates it thousands of times)."""
    from wmr.analysis.stability import spectral_radius, state_matrix
    from wmr.scenario.tuning import TUNED_GAINS, TUNED_OBSERVER

    i = _CH_INDEX[channel]
    m_t = true.inertia[i]
    phi = state_matrix(
        TUNED_GAINS.kp[i] * ratio,
        TUNED_GAINS.kd[i] * ratio,
        ratio * m_t,
        m_t,
        _DT,
        kind,
        gamma=TUNED_OBSERVER.gamma[i],
        eso_bandwidth=TUNED_OBSERVER.eso_bandwidth[i],
    )
    return spectral_radius(phi)


def predicted_boundaries(kind: str, channel: str, cfg, true=None) -> list[float]:
    """The ratios in ``cfg.boundary_search`` (``cfg`` a
    :class:`wmr.studies.mismatch.MismatchConfig`: not imported, the study builds on this module)
    where the loop's spectral radius crosses 1 (a log scan of 241 points, each crossing refined by
    ``brentq`` to 1e-12 relative), nearest to 1 first on each side: at most one below and one above
    1."""
    from scipy.optimize import brentq

    true = true_robot() if true is None else true
    lo, hi = cfg.boundary_search
    grid = np.geomspace(lo, hi, 241)
    f = [_rho(kind, channel, float(q), true) - 1.0 for q in grid]
    crossings = [
        float(
            math.exp(
                brentq(
                    lambda x: _rho(kind, channel, math.exp(x), true) - 1.0,
                    math.log(grid[j]),
                    math.log(grid[j + 1]),
                    rtol=1e-12,
                )
            )
        )
        for j in range(len(grid) - 1)
        if (f[j] > 0.0) != (f[j + 1] > 0.0)
    ]
    below = [q for q in crossings if q < 1.0]
    above = [q for q in crossings if q > 1.0]
    return ([max(below)] if below else []) + ([min(above)] if above else [])
