"""A second-order disturbance observer
===================================

A second-order ("type-2") disturbance observer, written only against :mod:`wmr.api`.

Per channel (docs/design.md "The velocity loop and its observer") ``m e'' = tau - delta``: nominal
inertia m [kg or kg m^2],
channel force tau [N or N m], velocity error e' = v - v_d [m/s or rad/s], lumped disturbance
delta = d + m v_d'. The paper's DOB (eq. 24, wmr's ``"dob"``) is the first-order filter
gamma / (s + gamma); this one estimates delta through

    delta_hat = Q(s) delta,    Q(s) = (2 gamma s + gamma^2) / (s + gamma)^2,
    1 - Q(s) = s^2 / (s + gamma)^2

(both poles at -gamma [rad/s]): the steady error for delta = A sin(w t) is A w^2 / (w^2 + gamma^2)
(first order: A w / sqrt(w^2 + gamma^2)), and a ramp in delta leaves none.

No e'': with tau_k held over step k, m (e'_{k+1} - e'_k) = tau_k dt - integral(delta), so the step
mean dbar_k = tau_k - m (e'_{k+1} - e'_k) / dt is exact one step later. Q, discretized exactly
(ZOH: x+ = Phi x + G dbar, delta_hat = C x), is run on it in the xi-form of the paper's DOB,
xi = x + G m e' / dt, which needs only the e' of the step's start:

    xi+ = Phi xi + G tau + (I - Phi) G m e' / dt,    delta_hat = C xi - C G m e' / dt

    [observer]                 # in a scenario TOML beside this file
    kind = "type2_dob:Type2DOB"
    [observer.params]
    gamma = [20.0, 20.0]       # [rad/s] per channel [v, omega]
"""

import numpy as np
from scipy.signal import cont2discrete

from wmr.api import Observer


class Type2DOB(Observer):
    """``delta_hat = (2 gamma s + gamma^2) / (s + gamma)^2 delta`` [N or N m], delta_hat(0) = 0."""

    def __init__(self, m: float, dt: float, gamma: float):
        super().__init__(m, dt)
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0 < gamma < 1e9:
            raise ValueError(f"gamma: expected a finite number > 0 [rad/s], got {gamma!r}")
        g = self.gamma = float(gamma)
        a = np.array([[0.0, 1.0], [-g * g, -2.0 * g]])  # controllable canonical form of Q
        c = np.array([[g * g, 2.0 * g]])
        sys = (a, np.array([[0.0], [1.0]]), c, np.zeros((1, 1)))
        phi, G, *_ = cont2discrete(sys, self.dt, method="zoh")
        k = self.m / self.dt
        bde = (np.eye(2) - phi) @ G * k
        (self._p11, self._p12), (self._p21, self._p22) = phi.tolist()  # plain floats: hot path
        self._g1, self._g2 = G[:, 0].tolist()
        self._b1, self._b2 = bde[:, 0].tolist()
        self._c1, self._c2 = c[0].tolist()
        self._cg = float((c @ G)[0, 0]) * k
        self.xi1 = self.xi2 = 0.0

    def reset(self, de0: float) -> None:
        k = self.m / self.dt  # x(0) = 0: delta_hat(0) = 0, no initial kick
        self.xi1, self.xi2 = self._g1 * k * de0, self._g2 * k * de0

    def estimate(self, de: float) -> float:
        return self._c1 * self.xi1 + self._c2 * self.xi2 - self._cg * de

    def update(self, tau: float, de: float) -> None:
        x1, x2 = self.xi1, self.xi2
        self.xi1 = self._p11 * x1 + self._p12 * x2 + self._g1 * tau + self._b1 * de
        self.xi2 = self._p21 * x1 + self._p22 * x2 + self._g2 * tau + self._b2 * de
