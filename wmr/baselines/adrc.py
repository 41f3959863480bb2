"""Linear active disturbance rejection control (``controller.kind = "adrc"``; Han, Gao 2003).

Each channel's velocity loop is a first-order plant ``e'' = (tau - delta) / m`` in its output
``y = e' = v - v_d`` (``delta = d + m v_d'``, the total disturbance: the reference's rate is
not fed forward, the observer finds it). The standard linear ADRC of such a plant is

* the extended-state observer (ESO) of :class:`wmr.control.observers.ExtendedStateObserver` with
  both poles at ``-w_o``: ``z1 -> e'``, ``z2 -> delta``, fed the channel force the actuators
  *applied* over the step (from ``tau_r_applied``, ``tau_l_applied``: nothing to wind up when
  a motor clips) and discretized exactly as there;
* the control law ``tau = z2 - m w_c z1``: the estimate of ``delta`` cancelled and the
  estimated ``e'`` driven to zero at the controller bandwidth ``w_c``.

With the estimate converged, ``e'' = -w_c e'``; a constant ``d`` is estimated exactly
(``z2 -> d``), so the steady-state velocity error is zero. The loop is linear: with a known
constant ``d`` on the ideal plant it is the analytic closed loop of (plant, ESO, law), which
tests/test_baselines.py computes.

Tuning (Gao's bandwidth parameterization): ``w_c`` [rad/s] per channel sets the tracking
speed (the torque of a velocity step ``Delta v`` is ``m w_c Delta v``: ``w_c = [1, 1]`` keeps
tuned-velocity's step inside the 1.5 N m motors); ``w_o`` [rad/s], usually 3-10 times
``w_c``, the observer's (default ``[10, 10]``: fast against the slow loop, slow against the
1 kHz sampling and the measurement noise). The nominal inertias ``m`` are the scenario's
``[nominal]`` model (``b0 = 1 / m``).
"""

from __future__ import annotations

from dataclasses import dataclass

from wmr.baselines._params import KinematicWeights, pair
from wmr.baselines.base import ChannelBaseline
from wmr.control.observers import ExtendedStateObserver


@dataclass(frozen=True)
class ADRCParams(KinematicWeights):
    """``[controller.params]`` of ``"adrc"``, per channel ``[v, omega]``: the controller
    bandwidth ``w_c`` and the observer bandwidth ``w_o`` [rad/s] (> 0)."""

    w_c: tuple[float, float] = (1.0, 1.0)
    w_o: tuple[float, float] = (10.0, 10.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        pair(self, "w_c")
        pair(self, "w_o")


class ADRCController(ChannelBaseline):
    """ESO + ``tau = z2 - m w_c z1`` per channel; records ``delta_hat_v``, ``delta_hat_w``
    [N, N m] (``z2``)."""

    name = "adrc"
    Params = ADRCParams
    extra_signals = ("delta_hat_v", "delta_hat_w")

    def design(self) -> None:
        self.observers = tuple(
            ExtendedStateObserver(m, self.dt, self.params.w_o[i])
            for i, m in enumerate(self.robot.inertia)
        )

    def build(self, m):
        ov, ow = self.observers
        # the ESO's exact discretization, as plain floats in closure cells (hot path)
        va11, va12, va21, va22 = ov._a11, ov._a12, ov._a21, ov._a22
        vb11, vb12, vb21, vb22 = ov._b11, ov._b12, ov._b21, ov._b22
        wa11, wa12, wa21, wa22 = ow._a11, ow._a12, ow._a21, ow._a22
        wb11, wb12, wb21, wb22 = ow._b11, ow._b12, ow._b21, ow._b22
        m_v, m_w = self.robot.inertia
        kv, kw = m_v * self.params.w_c[0], m_w * self.params.w_c[1]
        inv_r = 1.0 / self.robot.r
        R_over_r = self.robot.R / self.robot.r
        z1v = z2v = z1w = z2w = dev_prev = dew_prev = 0.0
        first = True

        def law(m, e_v, de_v, e_w, de_w, rate_v, rate_w):
            nonlocal z1v, z2v, z1w, z2w, dev_prev, dew_prev, first
            if first:
                first = False
                z1v, z2v, z1w, z2w = de_v, 0.0, de_w, 0.0
            else:
                tr, tl = m.tau_r_applied, m.tau_l_applied
                tv = (tr + tl) * inv_r  # the channel forces applied over the last step
                tw = (tr - tl) * R_over_r
                z1v, z2v = (
                    va11 * z1v + va12 * z2v + vb11 * tv + vb12 * dev_prev,
                    va21 * z1v + va22 * z2v + vb21 * tv + vb22 * dev_prev,
                )
                z1w, z2w = (
                    wa11 * z1w + wa12 * z2w + wb11 * tw + wb12 * dew_prev,
                    wa21 * z1w + wa22 * z2w + wb21 * tw + wb22 * dew_prev,
                )
            dev_prev, dew_prev = de_v, de_w
            return z2v - kv * z1v, z2w - kw * z1w

        def record_extra(views, j):
            views[0][j] = z2v
            views[1][j] = z2w

        return law, record_extra
