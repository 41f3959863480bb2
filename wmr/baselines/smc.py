"""Sliding-mode control with a boundary layer (``controller.kind = "smc"``).

Per channel, on the paper's error states (``e = integral(v - v_d)``, ``e' = v - v_d``) of
``m e'' = tau - delta``, ``delta = d + m v_d'`` with ``|d| <= d_max``:

    sliding variable   s = e' + lambda e                         [m/s; rad/s]
    law                tau = m v_d' - m lambda e' - (m eta + d_max) sat(s / phi)

(``sat(x) = max(-1, min(1, x))``). Then ``m s' = -(m eta + d_max) sat(s / phi) - d``, so outside
the boundary layer ``|s| > phi`` the reaching law ``s s' <= -eta |s|`` holds: ``|s|`` falls at
least at ``eta`` and the layer is reached by ``t_r <= (|s(0)| - phi) / eta <= |s(0)| / eta``
(exactly ``(|s(0)| - phi) / eta`` for ``d = 0``, up to the O(lambda dt) of the sampled loop).
Inside it ``s`` cannot leave (``s s' < 0`` at ``|s| = phi``) and on the surface ``s = 0`` the
error decays as ``e' = -lambda e``.

Tuning: ``lambda`` [1/s] sets the sliding dynamics; ``eta`` [m/s^2; rad/s^2] the reaching
speed (the torque it needs, ``m eta + d_max``, must fit the motors); ``d_max`` [N; N m] bounds
the unmodelled disturbance (the paper's 0.1 N and 0.15 N m by default); ``phi`` [m/s; rad/s]
trades chattering for a residual error: inside the layer the loop is linear with pole
``-(eta + d_max / m) / phi``, which the sampled loop needs well below ``1 / control_dt``
(checked when the controller is built).
"""

from __future__ import annotations

from dataclasses import dataclass

from wmr import _validate as V
from wmr.baselines._params import KinematicWeights, field_name, pair
from wmr.baselines.base import ChannelBaseline
from wmr.errors import ConfigError


@dataclass(frozen=True)
class SMCParams(KinematicWeights):
    """``[controller.params]`` of ``"smc"``, per channel ``[v, omega]``: ``lam`` [1/s], ``eta``
    [m/s^2; rad/s^2], ``phi`` [m/s; rad/s] (all > 0) and ``d_max`` [N; N m] (>= 0)."""

    lam: tuple[float, float] = (1.0, 0.5)
    eta: tuple[float, float] = (0.5, 0.3)
    phi: tuple[float, float] = (0.05, 0.05)
    d_max: tuple[float, float] = (0.2, 0.2)

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("lam", "eta", "phi"):
            pair(self, key)
        pair(self, "d_max", V.nonnegative)


class SMCController(ChannelBaseline):
    """The boundary-layer sliding-mode law above; records ``s_v``, ``s_w`` [m/s, rad/s]."""

    name = "smc"
    Params = SMCParams
    extra_signals = ("s_v", "s_w")

    def design(self) -> None:
        p = self.params
        self.switch_gain = tuple(
            m * p.eta[i] + p.d_max[i] for i, m in enumerate(self.robot.inertia)
        )
        for i, m in enumerate(self.robot.inertia):
            pole = self.switch_gain[i] / (m * p.phi[i])  # [1/s] inside the layer
            if pole * self.dt >= 1.0:
                raise ConfigError(
                    f"{field_name('phi')}[{i}]: the boundary layer's pole "
                    f"(eta + d_max / m) / phi = {pole:.6g} 1/s is too fast for control_dt = "
                    f"{self.dt} s (needs < 1 / control_dt); widen phi or lower eta"
                )

    def metadata(self) -> dict:
        return {**super().metadata(), "switch_gain": list(self.switch_gain)}

    def build(self, m):
        p = self.params
        m_v, m_w = self.robot.inertia
        lam_v, lam_w = p.lam
        ml_v, ml_w = m_v * lam_v, m_w * lam_w
        k_v, k_w = self.switch_gain
        inv_phi_v, inv_phi_w = 1.0 / p.phi[0], 1.0 / p.phi[1]
        s_v = s_w = 0.0

        def law(m, e_v, de_v, e_w, de_w, rate_v, rate_w):
            nonlocal s_v, s_w
            s_v = de_v + lam_v * e_v
            s_w = de_w + lam_w * e_w
            x_v = s_v * inv_phi_v
            x_w = s_w * inv_phi_w
            x_v = 1.0 if x_v > 1.0 else (-1.0 if x_v < -1.0 else x_v)
            x_w = 1.0 if x_w > 1.0 else (-1.0 if x_w < -1.0 else x_w)
            return m_v * rate_v - ml_v * de_v - k_v * x_v, m_w * rate_w - ml_w * de_w - k_w * x_w

        def record_extra(views, j):
            views[0][j] = s_v
            views[1][j] = s_w

        return law, record_extra
