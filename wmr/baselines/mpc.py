"""Model predictive control of both channels (``controller.kind = "mpc"``), a QP solved by OSQP
at a rate below the 1 kHz loop (``pip install 'wmr[mpc]'``).

Model: the LQR's (:mod:`wmr.baselines.lqr`) channel error states ``x = (e_v, e_v', e_w,
e_w')`` with the reference's rate fed forward, ``tau = m v_d' + u``, held over one MPC period
``T`` (``period``, a whole number of control steps): ``x_{j+1} = A x_j + B u_j``, the exact ZOH
double integrators at ``T``. Every ``T`` the controller solves::

    min  sum_{j<N} (x_j' Q x_j + u_j' R u_j) + x_N' P x_N
    s.t. x_0 = x(now),  x_{j+1} = A x_j + B u_j,
         lo <= (r/2) (tau_v + tau_w / R), (r/2) (tau_v - tau_w / R) <= hi   (wheel torques),
         |(v_j +- R omega_j) / r| <= wheel_speed_limit                       (wheel speeds)

over the horizon ``N`` (``horizon``), with ``Q = diag(q_e, q_de)`` per channel, ``R =
diag(r)`` and the terminal weight ``P`` the DARE's at ``T`` (the unconstrained solution is the
infinite-horizon LQR). ``(lo, hi)`` is ``Measurement.actuator.torque_range`` at the measured
wheel speeds, held over the horizon; the velocities ``v_j = v_d + j T v_d' + e_v'`` use the
reference's rate. The first input's wheel torques are held until the next solve, clipped into
``[lo + eps, hi - eps]`` (``eps = 1e-9 (hi - lo)``) so that the solver's tolerance never shows
as a violated limit.

The QP's matrices are built once (sparse, in OSQP's form); each solve updates only the bound
vectors in place and is warm-started from the previous solution. Solve times
(``time.perf_counter`` around ``solve``) are recorded as the signal ``mpc_solve_time`` [s] and
summarized in the trace's metadata (``solves``, ``solve_time_mean_s``, ``solve_time_max_s``,
``failed_solves``: a solve that does not converge holds the feedforward, clipped).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from wmr import _validate as V
from wmr.baselines._params import KinematicWeights, field_name, integer, pair
from wmr.baselines.base import ChannelBaseline
from wmr.baselines.kinematic import dlqr
from wmr.baselines.lqr import channel_model
from wmr.errors import ConfigError


def _limit(name: str, value: object) -> float:
    """A limit: a number > 0, or inf (none)."""
    if isinstance(value, float) and value == math.inf:
        return value
    return V.positive(name, value)


@dataclass(frozen=True)
class MPCParams(KinematicWeights):
    """``[controller.params]`` of ``"mpc"``.

    Attributes:
        horizon: Prediction horizon ``N`` [MPC periods] (an integer >= 1).
        period: The MPC's sampling period ``T`` [s] (a whole number of control steps).
        q_e, q_de, r: The weights of :class:`wmr.baselines.lqr.LQRParams`, per channel.
        wheel_speed_limit: Bound on each wheel's predicted speed [rad/s] (inf: none).
    """

    horizon: int = 20
    period: float = 0.02
    q_e: tuple[float, float] = (36.0, 4.0)
    q_de: tuple[float, float] = (1.0, 1.0)
    r: tuple[float, float] = (1.0, 1.0)
    wheel_speed_limit: float = math.inf

    def __post_init__(self) -> None:
        super().__post_init__()
        integer(self, "horizon", 1)
        object.__setattr__(self, "period", V.positive(field_name("period"), self.period))
        pair(self, "q_e")
        pair(self, "q_de", V.nonnegative)
        pair(self, "r")
        object.__setattr__(
            self,
            "wheel_speed_limit",
            _limit(field_name("wheel_speed_limit"), self.wheel_speed_limit),
        )


def _osqp():
    try:
        import osqp
    except ImportError:
        raise ConfigError(
            "controller.kind: 'mpc' needs OSQP, which is not installed (pip install 'wmr[mpc]')"
        ) from None
    return osqp


class MPCController(ChannelBaseline):
    """The constrained MPC above; records ``mpc_solve_time`` [s] (the latest solve's)."""

    name = "mpc"
    Params = MPCParams
    extra_signals = ("mpc_solve_time",)

    def design(self) -> None:
        p = self.params
        self.osqp = _osqp()
        sub = round(p.period / self.dt)
        if sub < 1 or abs(sub * self.dt - p.period) > 1e-9 * p.period:
            raise ConfigError(
                f"{field_name('period')}: must be a whole number (>= 1) of control_dt = "
                f"{self.dt} s, got {p.period!r}"
            )
        self.substeps = sub
        t = sub * self.dt
        a = np.zeros((4, 4))
        b = np.zeros((4, 2))
        q = np.zeros((4, 4))
        pn = np.zeros((4, 4))
        for i, m in enumerate(self.robot.inertia):
            ai, bi = channel_model(m, t)
            qi = np.diag([p.q_e[i], p.q_de[i]])
            _, pi = dlqr(ai, bi, qi, np.array([[p.r[i]]]))
            s = slice(2 * i, 2 * i + 2)
            a[s, s], b[s, i : i + 1], q[s, s], pn[s, s] = ai, bi, qi, pi
        self.model = (a, b)
        self.terminal = pn
        self._q, self._r = q, np.diag(p.r)

    def metadata(self) -> dict:
        out = {
            **super().metadata(),
            "rate_hz": 1.0 / (self.substeps * self.dt),
            "horizon": self.params.horizon,
        }
        stats = getattr(self, "stats", None)
        if stats is not None:
            n, total, worst, failed = stats()
            out.update(
                solves=n,
                solve_time_mean_s=total / n if n else 0.0,
                solve_time_max_s=worst,
                failed_solves=failed,
            )
        return out

    def _problem(self):
        """The OSQP problem (bounds to be set per solve) and views of its bound vectors."""
        import scipy.sparse as sp

        n_h = self.params.horizon
        a, b = self.model
        nx, nu = 4, 2
        r, big_r = self.robot.r, self.robot.R
        hess = sp.block_diag(
            [sp.kron(sp.eye(n_h), self._q), self.terminal, sp.kron(sp.eye(n_h), self._r)],
            format="csc",
        )
        ax = sp.kron(sp.eye(n_h + 1), -sp.eye(nx)) + sp.kron(sp.eye(n_h + 1, k=-1), a)
        bu = sp.kron(sp.vstack([sp.csc_matrix((1, n_h)), sp.eye(n_h)]), b)
        g = np.array([[0.5 * r, 0.5 * r / big_r], [0.5 * r, -0.5 * r / big_r]])  # wheels
        self.wheel_map = g
        rows = [
            sp.hstack([ax, bu]),
            sp.hstack([sp.csc_matrix((2 * n_h, (n_h + 1) * nx)), sp.kron(sp.eye(n_h), g)]),
        ]
        speed = math.isfinite(self.params.wheel_speed_limit)
        if speed:
            s = np.array([[0.0, 1.0 / r, 0.0, big_r / r], [0.0, 1.0 / r, 0.0, -big_r / r]])
            sel = sp.hstack([sp.csc_matrix((n_h, 1)), sp.eye(n_h)])  # x_1 .. x_N
            rows.append(sp.hstack([sp.kron(sel, s), sp.csc_matrix((2 * n_h, n_h * nu))]))
        cons = sp.vstack(rows, format="csc")
        lo = np.zeros(cons.shape[0])
        hi = np.zeros(cons.shape[0])
        prob = self.osqp.OSQP()
        prob.setup(
            hess,
            np.zeros(hess.shape[0]),
            cons,
            lo,
            hi,
            verbose=False,
            warm_starting=True,
            polishing=False,
            eps_abs=1e-7,
            eps_rel=1e-7,
            max_iter=10000,
        )
        n_eq = (n_h + 1) * nx
        return prob, lo, hi, n_eq, speed

    def build(self, m):
        prob, lo, hi, n_eq, speed = self._problem()
        n_h = self.params.horizon
        sub = self.substeps
        t_mpc = sub * self.dt
        (g11, g12), (g21, g22) = self.wheel_map.tolist()
        m_v, m_w = self.robot.inertia
        r, big_r = self.robot.r, self.robot.R
        inv_r, R_over_r = 1.0 / r, big_r / r
        torque_range = m.actuator.torque_range
        u0 = (n_h + 1) * 4  # index of u_0 in the solution
        lim = self.params.wheel_speed_limit
        steps_ahead = np.arange(1, n_h + 1, dtype=float) * t_mpc
        nv = n_eq + 2 * n_h  # first wheel-speed row
        status = self.osqp.SolverStatus
        solved = (int(status.OSQP_SOLVED), int(status.OSQP_SOLVED_INACCURATE))
        perf = time.perf_counter
        k = 0
        tv = tw = last = total = worst = 0.0
        n_solves = failed = 0

        def law(m, e_v, de_v, e_w, de_w, rate_v, rate_w):
            nonlocal k, tv, tw, last, total, worst, n_solves, failed
            if k % sub == 0:
                lo_r, hi_r = torque_range(m.wheel_speed_r)
                lo_l, hi_l = torque_range(m.wheel_speed_l)
                fv, fw = m_v * rate_v, m_w * rate_w  # the feedforward
                ff_r, ff_l = g11 * fv + g12 * fw, g21 * fv + g22 * fw
                lo[:4] = hi[:4] = (-e_v, -de_v, -e_w, -de_w)  # -x_0 (rows: -x_0 = -x(now))
                lo[n_eq:nv:2], hi[n_eq:nv:2] = lo_r - ff_r, hi_r - ff_r
                lo[n_eq + 1 : nv : 2], hi[n_eq + 1 : nv : 2] = lo_l - ff_l, hi_l - ff_l
                if speed:
                    v_j = (m.v - de_v) + rate_v * steps_ahead  # v_d predicted
                    w_j = (m.omega - de_w) + rate_w * steps_ahead
                    ref_r = (v_j + big_r * w_j) * inv_r
                    ref_l = (v_j - big_r * w_j) * inv_r
                    lo[nv::2], hi[nv::2] = -lim - ref_r, lim - ref_r
                    lo[nv + 1 :: 2], hi[nv + 1 :: 2] = -lim - ref_l, lim - ref_l
                prob.update(l=lo, u=hi)
                t0 = perf()
                res = prob.solve(raise_error=False)  # a failed solve is counted, below
                last = perf() - t0
                total += last
                worst = last if last > worst else worst
                n_solves += 1
                if res.info.status_val in solved:
                    uv, uw = res.x[u0], res.x[u0 + 1]
                else:
                    failed += 1
                    uv = uw = 0.0
                w_r = ff_r + g11 * uv + g12 * uw
                w_l = ff_l + g21 * uv + g22 * uw
                # the solver's tolerance never shows as a violated limit
                eps_r = 1e-9 * (hi_r - lo_r) if hi_r - lo_r < math.inf else 0.0
                eps_l = 1e-9 * (hi_l - lo_l) if hi_l - lo_l < math.inf else 0.0
                w_r = min(max(w_r, lo_r + eps_r), hi_r - eps_r)
                w_l = min(max(w_l, lo_l + eps_l), hi_l - eps_l)
                tv = (w_r + w_l) * inv_r  # held, as wheel torques, until the next solve
                tw = (w_r - w_l) * R_over_r
            k += 1
            return tv, tw

        def record_extra(views, j):
            views[0][j] = last

        self.stats = lambda: (n_solves, total, worst, failed)
        return law, record_extra
