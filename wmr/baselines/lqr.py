"""LQR on the channel error dynamics (``controller.kind = "lqr"``).

Per channel, the paper's error states ``x = (e, e')`` (``e = integral(v - v_d)``) of
``m e'' = tau - delta`` with the known part of ``delta`` fed forward, ``tau = m v_d' + u``,
leave ``m e'' = u - d``: a double integrator. Its exact ZOH discretization at control_dt

    x_{k+1} = A x_k + B u_k,   A = [[1, dt], [0, 1]],   B = [[dt^2 / (2 m)], [dt / m]],

and the cost ``sum(q_e e^2 + q_de e'^2 + r u^2)`` give, by the discrete algebraic Riccati
equation ``P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q`` (scipy.linalg.solve_discrete_are), the
gain ``K = (R + B'PB)^-1 B'PA`` and the law ``u = -K x``. Integral action comes from ``e``: a
constant ``d`` is held at ``e = -d / k_e`` with ``e' = 0``.

Tuning: with ``q_de`` small, the continuous-time limit is ``k_e = sqrt(q_e / r)``,
``k_de = sqrt(q_de / r + 2 m k_e)``, i.e. ``wn^2 = k_e / m`` and a damping ratio of about
``1 / sqrt(2)``. The defaults ``q_e = [36, 4]``, ``q_de = [1, 1]``, ``r = [1, 1]`` put the
nominal loops near the tuned presets' (wn ~ 0.82, 0.63 rad/s, zeta ~ 0.71) so that the
commanded wheel torques of tuned-velocity stay inside the 1.5 N m motors.

In trajectory mode the velocity reference comes from the kinematic LQR
(:mod:`wmr.baselines.kinematic`), and ``v_d'`` is its backward difference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmr.baselines._params import KinematicWeights, pair
from wmr.baselines.base import ChannelBaseline
from wmr.baselines.kinematic import dlqr


def channel_model(m: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of one channel's double integrator ``m e'' = u`` held over ``dt`` [s]."""
    return np.array([[1.0, dt], [0.0, 1.0]]), np.array([[0.5 * dt * dt / m], [dt / m]])


@dataclass(frozen=True)
class LQRParams(KinematicWeights):
    """``[controller.params]`` of ``"lqr"``, per channel ``[v, omega]``.

    Attributes:
        q_e: Weight on ``e`` [N^2/m^2; N^2 m^2/rad^2 on omega] (> 0).
        q_de: Weight on ``e'`` [N^2 s^2/m^2; N^2 m^2 s^2/rad^2] (>= 0).
        r: Weight on the channel force ``u`` [1] (> 0).
    """

    q_e: tuple[float, float] = (36.0, 4.0)
    q_de: tuple[float, float] = (1.0, 1.0)
    r: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        pair(self, "q_e")
        from wmr import _validate as V

        pair(self, "q_de", V.nonnegative)
        pair(self, "r")


class LQRController(ChannelBaseline):
    """``tau = m v_d' - K (e, e')`` per channel, ``K`` from the DARE (gains: :attr:`gains`
    [N/m, N s/m; N m/rad, N m s/rad]; Riccati solutions: :attr:`riccati`)."""

    name = "lqr"
    Params = LQRParams

    def design(self) -> None:
        p = self.params
        gains, riccati = [], []
        for i, m in enumerate(self.robot.inertia):
            a, b = channel_model(m, self.dt)
            k, sol = dlqr(a, b, np.diag([p.q_e[i], p.q_de[i]]), np.array([[p.r[i]]]))
            gains.append(tuple(k[0].tolist()))
            riccati.append(sol)
        self.gains = tuple(gains)
        self.riccati = tuple(riccati)

    def metadata(self) -> dict:
        return {**super().metadata(), "gains": [list(g) for g in self.gains]}

    def build(self, m):
        (k1_v, k2_v), (k1_w, k2_w) = self.gains
        m_v, m_w = self.robot.inertia

        def law(m, e_v, de_v, e_w, de_w, rate_v, rate_w):
            return (
                m_v * rate_v - (k1_v * e_v + k2_v * de_v),
                m_w * rate_w - (k1_w * e_w + k2_w * de_w),
            )

        return law, None
