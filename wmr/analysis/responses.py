"""Analysis of traces: the effective lumped disturbance, sinusoid fits, closed-loop responses.

**Effective lumped disturbance.** On the ideal plant the true ``delta = d + m v_d'`` is known.
On the MuJoCo plant it is not: slope gravity, rolling and contact friction, payload inertia and
tyre compliance all act on the robot, and the trace's ``delta_v`` holds only the injected
``d_v + m_v v_d'``. What the observers try to estimate is *everything the nominal model does not
explain*. Over control step k the loop holds ``tau_k`` (the torque the motors actually apply,
i.e. the command clipped to the motor limit), so the nominal model ``m e'' = tau - delta``
integrated over the step gives the exact identity

    dbar_k = tau_k - m (e'_{k+1} - e'_k) / dt                                  [N or N m]

``dbar_k`` is the step-mean of the effective lumped disturbance over ``[t_k, t_{k+1}]``. On the
ideal plant it equals the step-mean of the true ``delta`` (to float rounding); on MuJoCo it is
the definition of delta. ``e'`` here is the plant's ``v - v_d`` (the trace's ``v``, not the
noisy ``v_meas``), so measurement noise does not enter it.

**Sinusoid fits.** :func:`fit_sinusoid` measures the amplitude of a known frequency by linear
least squares on ``[sin, cos, 1]`` over an integer number of periods (which makes the columns
orthogonal on a uniform grid and rejects every other harmonic of the fit window).

**Closed-loop responses.** :func:`continuous_response` evaluates the analytic curves of the
continuous closed loop ``m e'' + kd e' + kp e = delta_hat - delta``, ``delta_hat = G(s) delta``;
:func:`discrete_response` the exact frequency response of the sampled loop as implemented
(trapezoidal ``e``, ZOH torque, the observers' discrete updates, step-mean disturbance), which
the ideal plant must reproduce to the fit's precision.
"""

from __future__ import annotations

import math

import numpy as np

from wmr.control.observers import estimate_transfer
from wmr.dynamics import wheel_to_channel
from wmr.trace import Trace

CHANNEL_KEYS = {
    "v": ("v", "v_ref", "tau_v", "delta_hat_v", "delta_v", "m_v"),
    "omega": ("omega", "omega_ref", "tau_w", "delta_hat_w", "delta_w", "m_w"),
}


# --- effective lumped disturbance ------------------------------------------------------------


def applied_channel_torques(trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    """``(tau_v [N], tau_w [N m])`` the plant applied at each record: on MuJoCo the clipped
    ``tau_*_applied`` mapped with :func:`wmr.dynamics.wheel_to_channel`, else the command."""
    if "tau_r_applied" in trace:
        return wheel_to_channel(
            trace["tau_r_applied"], trace["tau_l_applied"], trace.meta["r"], trace.meta["R"]
        )
    return trace["tau_v"], trace["tau_w"]


def effective_disturbance(trace: Trace) -> dict[str, np.ndarray]:
    """``{"v": dbar_v [N], "omega": dbar_w [N m]}``: the step-mean effective lumped disturbance
    (module docstring), one value per record; the last record (no next sample) repeats the
    previous value.

    Exact for ``record_every == 1``. With ``record_every = n > 1`` it is the same formula over
    the n-step record interval with the torque at its start: an approximation (the torque
    changes inside the interval).
    """
    dt = trace.meta["control_dt"] * trace.meta.get("record_every", 1)
    tau = dict(zip(("v", "omega"), applied_channel_torques(trace), strict=False))
    out = {}
    for ch, (sig, ref, _, _, _, mkey) in CHANNEL_KEYS.items():
        de = trace[sig] - trace[ref]
        m = trace.meta[mkey]
        d = np.empty_like(de)
        if len(de) > 1:
            d[:-1] = tau[ch][:-1] - m * np.diff(de) / dt
            d[-1] = d[-2]
        else:
            d[:] = 0.0
        out[ch] = d
    return out


# --- sinusoid fits --------------------------------------------------------------------------


def fit_window(
    t: np.ndarray, freq_hz: float, periods: int | None = None, t_start: float | None = None
) -> slice:
    """The samples of the last integer number of periods of ``freq_hz`` in ``t``: ``periods``
    of them if given, else as many as fit after ``t_start`` (default: the whole record).
    Raises ValueError if not one period fits."""
    t = np.asarray(t)
    dt = float(t[1] - t[0])
    per = 1.0 / freq_hz
    span = t[-1] - (t[0] if t_start is None else t_start)
    n_per = int(math.floor(span / per + 1e-9)) if periods is None else int(periods)
    if n_per < 1 or n_per * per > t[-1] - t[0] + 1e-9:
        raise ValueError(f"fit window: not one period of {freq_hz} Hz in {span:.4g} s")
    n = int(round(n_per * per / dt))
    return slice(len(t) - n, len(t))


def fit_sinusoid(
    t, y, freq_hz: float, periods: int | None = None, t_start: float | None = None
) -> dict[str, float]:
    """Least-squares fit ``y ~ a sin(w t) + b cos(w t) + c`` over the last integer number of
    periods (:func:`fit_window`). Returns ``amplitude = hypot(a, b)``, ``phase`` [rad] (of
    ``amplitude sin(w t + phase)``), ``offset = c``, ``residual_rms`` and ``n`` (samples)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    sl = fit_window(t, freq_hz, periods, t_start)
    tt, yy = t[sl], y[sl]
    w = 2.0 * math.pi * freq_hz
    a_mat = np.column_stack([np.sin(w * tt), np.cos(w * tt), np.ones_like(tt)])
    coef, *_ = np.linalg.lstsq(a_mat, yy, rcond=None)
    a, b, c = (float(x) for x in coef)
    res = yy - a_mat @ coef
    return {
        "amplitude": math.hypot(a, b),
        "phase": math.atan2(b, a),
        "offset": c,
        "residual_rms": float(np.sqrt(np.mean(res * res))),
        "n": int(len(tt)),
    }


# --- closed-loop frequency responses ---------------------------------------------------------


def continuous_response(kind: str, freq_hz, m: float, kp: float, kd: float, **obs) -> dict:
    """Analytic steady amplitudes per unit disturbance amplitude, continuous loop:
    ``ripple = |e'|/A = |s (1 - G) / (m s^2 + kd s + kp)|`` with ``G`` from
    :func:`wmr.control.observers.estimate_transfer`, and
    ``estimation = |delta - delta_hat|/A = |1 - G|`` (DOB: ``w / sqrt(w^2 + gamma^2)``)."""
    s = 2j * math.pi * np.asarray(freq_hz, dtype=float)
    g = estimate_transfer(kind, s, **obs)
    return {
        "ripple": np.abs(s * (1.0 - g) / (m * s * s + kd * s + kp)),
        "estimation": np.abs(1.0 - g),
    }


def _observer_matrices(kind: str, m: float, dt: float, gamma: float, eso_bandwidth: float):
    """The observer as a discrete LTI system ``x+ = A x + B [tau, e']``,
    ``delta_hat = C x + D [tau, e']`` (built from the implementation in wmr.control.observers)."""
    from wmr.control import observers as O

    if kind == "none":
        return np.zeros((1, 1)), np.zeros((1, 2)), np.zeros((1, 1)), np.zeros((1, 2))
    if kind == "dob":
        o = O.FirstOrderDOB(m, dt, gamma)
        return (
            np.array([[o.a]]),
            np.array([[o._one_minus_a, o._one_minus_a * o._gm]]),
            np.array([[1.0]]),
            np.array([[0.0, -o._gm]]),
        )
    if kind == "tde":
        # states: tau_{k-1}, e'_{k-1}
        k = m / dt
        return (np.zeros((2, 2)), np.eye(2), np.array([[1.0, k]]), np.array([[0.0, -k]]))
    if kind == "eso":
        o = O.ExtendedStateObserver(m, dt, eso_bandwidth)
        return (
            np.array([[o._a11, o._a12], [o._a21, o._a22]]),
            np.array([[o._b11, o._b12], [o._b21, o._b22]]),
            np.array([[0.0, 1.0]]),
            np.zeros((1, 2)),
        )
    raise ValueError(f"observer kind {kind!r}")


def _loop_system(
    z: complex,
    obs,
    m: float,
    kp: float,
    kd: float,
    dt: float,
    actuator_delay: int = 0,
    measurement_delay: int = 0,
    step_mean: bool = False,
):
    """The sampled loop at ``z`` as ``M x = rhs`` with unknowns ``x = [X (observer state, n),
    DE, TAU, DH]`` (e', tau, delta_hat); ``rhs`` is returned zero for the caller to drive.

    Rows: observer ``(z I - A) X - B [TAU, E'_meas] = 0``; plant ``m (z - 1) DE - dt TAU =
    -dt DBAR``; controller ``TAU - DH + (kp ti + kd) E'_meas = 0`` with the trapezoidal
    integral ``E = ti E'``, ``ti = dt/2 (z + 1)/(z - 1)``; output ``DH - C X - D [TAU,
    E'_meas] = 0``. Measurement noise enters through ``E'_meas = H DE + N``.

    Delays (``[actuator] delay``, ``[sensors] delay``, whole control steps): the plant is driven
    by ``z^-Ka TAU`` while the observer goes on with ``TAU`` (it does not know the delay), and
    the controller sees ``H = z^-Km`` of the true e'. ``step_mean``: the velocity is the
    encoders' mean over the last step, ``H = z^-Km (1 + z^-1) / 2`` (exact without disturbance:
    the held torque makes e' linear over the step).
    """
    a_o, b_o, c_o, d_o = obs
    n = a_o.shape[0]
    ti = 0.5 * dt * (z + 1.0) / (z - 1.0)
    ide, itau, idh = n, n + 1, n + 2
    M_ = np.zeros((n + 3, n + 3), dtype=complex)
    h = z ** (-measurement_delay) * ((1.0 + 1.0 / z) / 2.0 if step_mean else 1.0)
    M_[:n, :n] = z * np.eye(n) - a_o
    M_[:n, itau] = -b_o[:, 0]
    M_[:n, ide] = -b_o[:, 1] * h
    M_[n, ide] = m * (z - 1.0)
    M_[n, itau] = -dt * z ** (-actuator_delay)
    M_[n + 1, itau] = 1.0
    M_[n + 1, idh] = -1.0
    M_[n + 1, ide] = (kp * ti + kd) * h
    M_[n + 2, idh] = 1.0
    M_[n + 2, :n] = -c_o[0]
    M_[n + 2, itau] = -d_o[0, 0]
    M_[n + 2, ide] = -d_o[0, 1] * h
    return M_, np.zeros(n + 3, dtype=complex), (ide, itau, idh), ti


def discrete_response(
    kind: str,
    freq_hz,
    m: float,
    kp: float,
    kd: float,
    dt: float = 0.001,
    gamma: float = 20.0,
    eso_bandwidth: float = 40.0,
    actuator_delay: int = 0,
    measurement_delay: int = 0,
) -> dict:
    """Exact steady response of the sampled loop of wmr.loop on the ideal plant to
    ``delta = A sin(w t)``, per unit A: ``ripple = |e'_k|/A``, ``estimation = |dbar_k -
    delta_hat_k|/A`` (dbar: the step-mean, :func:`effective_disturbance`) and ``torque =
    |tau_k|/A``.

    Per step: ``m (e'_{k+1} - e'_k) = dt (tau_k - dbar_k)``, ``e_k`` the trapezoidal integral of
    ``e'``, ``tau_k = delta_hat_k - kp e_k - kd e'_k``; ``dbar_k = A e^{jw t_k} (z - 1)/(jw dt)``
    with ``z = e^{jw dt}``. Solved as a linear system per frequency (:func:`_loop_system`).
    ``actuator_delay``, ``measurement_delay``: whole control steps (the plant gets ``z^-Ka
    tau``, the controller sees ``z^-Km e'``; ``torque`` is the command). A loop that is not
    stable has no steady response: the values are then what the formula gives, meaningless.
    """
    obs = _observer_matrices(kind, m, dt, gamma, eso_bandwidth)
    freqs = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    out = {"ripple": [], "estimation": [], "torque": []}
    for f in freqs:
        w = 2.0 * math.pi * f
        z = complex(math.cos(w * dt), math.sin(w * dt))
        dbar = (z - 1.0) / (1j * w * dt)
        M_, rhs, (ide, itau, idh), _ = _loop_system(
            z, obs, m, kp, kd, dt, actuator_delay, measurement_delay
        )
        rhs[ide] = -dt * dbar  # the plant row, driven by the disturbance
        sol = np.linalg.solve(M_, rhs)
        out["ripple"].append(abs(sol[ide]))
        out["estimation"].append(abs(dbar - sol[idh]))
        out["torque"].append(abs(sol[itau]))
    return {k: np.array(v) for k, v in out.items()}


def noise_response(
    kind: str,
    m: float,
    kp: float,
    kd: float,
    dt: float = 0.001,
    gamma: float = 20.0,
    eso_bandwidth: float = 40.0,
    n_freq: int = 4096,
    *,
    actuator_delay: int = 0,
    measurement_delay: int = 0,
    step_mean: bool = False,
    differenced: bool = False,
) -> dict[str, float]:
    """RMS of ``delta_hat``, ``tau`` and the true ``e'`` per unit RMS of white measurement noise
    on ``e'`` (the controller and observer see ``e' + n_k``; no disturbance), for the sampled
    loop on the ideal plant: ``sqrt(mean over theta of |H(e^{j theta})|^2)`` (Parseval).
    Units: [N/(m/s)] on the v channel, [N m/(rad/s)] on omega.

    ``actuator_delay``, ``measurement_delay``, ``step_mean``: as :func:`_loop_system` (the
    noise is added after the delay, as wmr.loop adds it). ``differenced``: the noise is ``n_k =
    w_{k-1} - w_k`` of a white ``w`` of unit RMS (a quantized speed: the count error of the
    angle differenced over the step), ``|1 - z^-1|^2`` on its spectrum (RMS sqrt(2))."""
    obs = _observer_matrices(kind, m, dt, gamma, eso_bandwidth)
    b_o, d_o = obs[1], obs[3]
    n = b_o.shape[0]
    # midpoint grid on (0, pi): |H|^2 is even in theta
    thetas = (np.arange(n_freq) + 0.5) * math.pi / n_freq
    acc = {"delta_hat": 0.0, "tau": 0.0, "de": 0.0}
    for th in thetas:
        z = complex(math.cos(th), math.sin(th))
        M_, rhs, (ide, itau, idh), ti = _loop_system(
            z, obs, m, kp, kd, dt, actuator_delay, measurement_delay, step_mean
        )
        # the noise N enters every row that uses the measured e'
        nz = (1.0 - 1.0 / z) if differenced else 1.0
        rhs[:n] = b_o[:, 1] * nz
        rhs[n + 1] = -(kp * ti + kd) * nz
        rhs[n + 2] = d_o[0, 1] * nz
        sol = np.linalg.solve(M_, rhs)
        acc["delta_hat"] += abs(sol[idh]) ** 2
        acc["tau"] += abs(sol[itau]) ** 2
        acc["de"] += abs(sol[ide]) ** 2
    return {k: math.sqrt(v / n_freq) for k, v in acc.items()}
