"""The reduced model's parameters from a log, by least squares on the sampled loop's identity.

**The identity.** Over sample k the channel force ``u_k`` is held (zero-order hold), and the
reduced model ``m x' = u - d`` integrated over the step gives the exact per-step identity of
docs/physics.md "What delta means": ``u_k - m (x_{k+1} - x_k) / dt_k = d_k``, ``d_k`` the
step-mean of everything the force does not explain. Here ``d`` is modelled as friction,
``d = b x + c sgn(x)`` (viscous ``b`` and Coulomb ``c``, per channel), evaluated at the
sample's start (exact for the ideal plant, which has none; O(dt) otherwise).

**The fit.** Summed over the samples before k, the identity is, with ``a = 1/m``,

    y_k = x_0 + a U_k - (b a) Y_k - (c a) C_k + e_k,
    U_k = sum_{i<k} u_i dt_i,  Y_k = sum_{i<k} y_i dt_i,  C_k = sum_{i<k} sgn(y_i) dt_i

linear in ``theta = (x_0, a, b a, c a)``: ordinary least squares on the *measured* velocities
``y`` (``v`` from the wheel speeds, ``omega`` from the gyro). It is the per-step identity,
not its differenced form, that is fitted because of the noise: differenced, a measurement
noise of ``sigma`` puts ``sqrt(2) sigma / dt`` (14 m/s^2 at 1 ms and 0.01 m/s) into the
regressor ``(y_{k+1} - y_k) / dt`` of the inertia, an errors-in-variables bias towards zero
that no interval covers; summed, the noise stays where least squares wants it, on ``y``.

**Noise assumptions** behind the 95 % intervals (Student t on ``n - p`` degrees of freedom,
``p`` the number of parameters, the residual standard error ``s``): the velocity measurement
errors ``e_k`` are independent, zero-mean, of one variance (Gaussian for the t quantile; for
large n the normal limit holds anyway); the force ``u`` is known exactly (open loop: the
applied torques of :mod:`wmr.identify.excitation`, independent of the noise); the model holds
(no unmodelled disturbance, which would make the residual a random walk: the report gives the
residual's lag-1 autocorrelation, near 0 when the assumptions hold, near 1 when they do not and
the intervals are then too narrow). The friction regressors ``Y, C`` are built from the
measured ``y``: their error (a random walk of ``sigma dt sqrt(k)``) is negligible against the
signal for the excitations here (coverage is checked over seeds, tests/test_identify.py).
The interval of ``m = 1/a`` is the exact image of ``a``'s (same coverage); those of ``b, c``
are first-order (delta method).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wmr.errors import ConfigError

LEVEL = 0.95
FRICTION = ("none", "viscous", "coulomb", "both")
#: per channel: the force's name, the velocity's, the inertia key, units of (m, b, c)
CHANNELS = {
    "v": ("tau_v", "v", "m_v", ("kg", "N s/m", "N")),
    "omega": ("tau_w", "omega", "m_w", ("kg m^2", "N m s/rad", "N m")),
}


@dataclass(frozen=True, eq=False)
class ChannelFit:
    """One channel's estimates (module docstring).

    Attributes:
        channel: ``"v"`` or ``"omega"``. names: the parameters fitted, ``("m", "b", "c")`` or
            a prefix/subset of the friction terms. estimate, interval, std_error: dicts by
            name (units in :data:`CHANNELS`). sigma: residual standard error [m/s or rad/s].
        n, dof: samples and degrees of freedom. lag1: lag-1 autocorrelation of the residual.
        residual: ``y - fit`` per sample [m/s or rad/s]. step_residual: the per-step identity
            ``u_k - m (y_{k+1} - y_k) / dt_k - friction`` with the estimates [N or N m].
    """

    channel: str
    names: tuple[str, ...]
    estimate: dict
    interval: dict
    std_error: dict
    sigma: float
    n: int
    dof: int
    lag1: float
    residual: np.ndarray = field(repr=False)
    step_residual: np.ndarray = field(repr=False)
    fitted: np.ndarray = field(repr=False)

    def covers(self, name: str, value: float) -> bool:
        lo, hi = self.interval[name]
        return lo <= value <= hi

    def summary(self) -> dict:
        return {
            "estimate": dict(self.estimate),
            "interval_95": {k: list(v) for k, v in self.interval.items()},
            "std_error": dict(self.std_error),
            "residual_std_error": self.sigma,
            "residual_rms": float(np.sqrt(np.mean(self.residual**2))),
            "residual_lag1_autocorrelation": self.lag1,
            "samples": self.n,
            "dof": self.dof,
        }


def _terms(friction: str) -> tuple[str, ...]:
    from wmr import _validate as V

    V.choice("friction", friction, FRICTION)
    return {"none": (), "viscous": ("b",), "coulomb": ("c",), "both": ("b", "c")}[friction]


def fit_channel(
    channel: str, t: np.ndarray, u: np.ndarray, y: np.ndarray, friction: str = "both"
) -> ChannelFit:
    """Fit ``channel`` from sample times ``t`` [s], held forces ``u`` [N or N m] and measured
    velocities ``y`` [m/s or rad/s] (module docstring)."""
    from scipy import stats

    terms = _terms(friction)
    force = CHANNELS[channel][0]
    dt = np.diff(t)
    n = len(t)

    def summed(x):
        s = np.zeros(n)
        np.cumsum(x[:-1] * dt, out=s[1:])
        return s

    sgn = np.sign(y)
    cols = [np.ones(n), summed(u)]
    cols += [-summed(y) if k == "b" else -summed(sgn) for k in terms]
    X = np.column_stack(cols)
    # columns scaled to unit norm: the conditioning of lstsq and of the covariance inverse
    scale = np.linalg.norm(X, axis=0)
    if not np.all(scale > 0.0) or not np.any(u != 0.0):
        raise ConfigError(
            f"{force}: the log does not excite the {channel} channel (its force is zero throughout)"
        )
    Xs = X / scale
    theta_s, _, rank, _ = np.linalg.lstsq(Xs, y, rcond=None)
    p = X.shape[1]
    if rank < p:
        raise ConfigError(
            f"{force}: the {channel} channel's regressors are collinear (rank {rank} of {p}): "
            f"the excitation cannot separate inertia and friction; use --friction none"
        )
    theta = theta_s / scale
    fitted = X @ theta
    res = y - fitted
    dof = n - p
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.inv(Xs.T @ Xs) / np.outer(scale, scale)
    q = float(stats.t.ppf(0.5 + LEVEL / 2.0, dof))
    a, sa = theta[1], math.sqrt(cov[1, 1])
    lo_a, hi_a = a - q * sa, a + q * sa
    if not lo_a > 0.0:
        raise ConfigError(
            f"{force}: the {channel} channel's inverse inertia 1/m = {a:.4g} +- {q * sa:.3g} "
            f"is not clearly positive (too little excitation for this noise)"
        )
    a = float(a)
    m = 1.0 / a
    est = {"m": m}
    interval = {"m": (1.0 / float(hi_a), 1.0 / float(lo_a))}
    se = {"m": sa / a**2}  # first order: the interval above is the exact one
    for j, k in enumerate(terms, start=2):
        g = float(theta[j]) / a  # b or c
        grad = np.zeros(p)
        grad[1] = -theta[j] / a**2
        grad[j] = 1.0 / a
        sg = math.sqrt(max(float(grad @ cov @ grad), 0.0))
        est[k] = g
        interval[k] = (g - q * sg, g + q * sg)
        se[k] = sg
    fric = np.zeros(n)
    if "b" in est:
        fric += est["b"] * y
    if "c" in est:
        fric += est["c"] * sgn
    step = np.empty(n)
    step[:-1] = u[:-1] - m * np.diff(y) / dt - fric[:-1]
    step[-1] = step[-2]
    r0, r1 = res[:-1] - res[:-1].mean(), res[1:] - res[1:].mean()
    den = math.sqrt(float(r0 @ r0) * float(r1 @ r1))
    lag1 = float(r0 @ r1) / den if den > 0.0 else 0.0
    return ChannelFit(
        channel=channel,
        names=("m", *terms),
        estimate=est,
        interval=interval,
        std_error=se,
        sigma=math.sqrt(s2),
        n=n,
        dof=dof,
        lag1=lag1,
        residual=res,
        step_residual=step,
        fitted=fitted,
    )


@dataclass(frozen=True, eq=False)
class ReducedFit:
    """Both channels' fits of one log (:func:`fit`), with the log's name and geometry."""

    name: str
    v: ChannelFit
    omega: ChannelFit
    wheel_radius: float
    half_track: float
    friction: str
    t: np.ndarray = field(repr=False)

    @property
    def m_v(self) -> float:
        return self.v.estimate["m"]

    @property
    def m_w(self) -> float:
        return self.omega.estimate["m"]

    def nominal(self):
        """The identified inertias as a :class:`wmr.scenario.types.NominalModel` (the geometry
        is the log's, not identified: left to the robot)."""
        from wmr.scenario.types import NominalModel

        return NominalModel(m_v=self.m_v, m_w=self.m_w)

    def nominal_toml(self) -> str:
        """The ``[nominal]`` table, ready to paste into a scenario."""
        lo_v, hi_v = self.v.interval["m"]
        lo_w, hi_w = self.omega.interval["m"]
        return (
            f"# identified by wmr identify --model reduced from {self.name!r}; 95 % intervals:\n"
            f"#   m_v in [{lo_v!r}, {hi_v!r}] kg, m_w in [{lo_w!r}, {hi_w!r}] kg m^2\n"
            f"[nominal]\nm_v = {self.m_v!r}\nm_w = {self.m_w!r}\n"
        )

    def summary(self) -> dict:
        return {
            "name": self.name,
            "model": "reduced",
            "friction": self.friction,
            "level": LEVEL,
            "wheel_radius": self.wheel_radius,
            "half_track": self.half_track,
            "m_v": self.m_v,
            "m_w": self.m_w,
            "channels": {"v": self.v.summary(), "omega": self.omega.summary()},
        }


def fit(log, friction: str = "both") -> ReducedFit:
    """Fit both channels of ``log`` (a :class:`wmr.identify.log.RobotLog`)."""
    _terms(friction)
    tau_v, tau_w = log.channel_forces()
    return ReducedFit(
        name=log.name,
        v=fit_channel("v", log.t, tau_v, log.v, friction),
        omega=fit_channel("omega", log.t, tau_w, log.omega, friction),
        wheel_radius=log.wheel_radius,
        half_track=log.half_track,
        friction=friction,
        t=log.t,
    )
