"""The paper's controller on arrays of N runs: eq. 22 with its observers and, in trajectory
mode, the tracking law (eqs. 34-35 or Kanayama's), as
:class:`wmr.control.paper_controller.PaperController` computes them for one run (``anti_windup =
"none"``: the observers are fed the commanded channel forces), with the same operations in the same
order.

The vectorized controller protocol (what the batched loop calls, :mod:`wmr.batch.driver`):
``reset(m)`` once with the first :class:`~wmr.batch.measure.BatchMeasurement`;
``compute(m) -> (tau_r, tau_l)``, two arrays of N [N m] that the controller owns and rewrites
at every step; ``signals`` (names) and ``arrays`` (name -> the array of N holding that signal
after ``compute``) for the trace; ``metadata(i)`` for run i's trace.
"""

from __future__ import annotations

import numpy as np

from wmr.batch import observers
from wmr.batch.measure import BatchMeasurement, Scratch, atan_into, sinc_into
from wmr.batch.observers import make_batch_observer
from wmr.control.laws import TWO_OVER_PI
from wmr.control.paper_controller import SIGNALS, PaperController
from wmr.scenario.params import TRACKING_LAWS


def _col(values) -> np.ndarray:
    return np.array(list(values), dtype=float)


class PaperLaw:
    """Eqs. 34-35 of N runs: ``v_c = v_r cos(th_e) + rho1 (2/pi) atan(x_e)``,
    ``w_c = w_r + rho2 v_r y_e / (1 + x_e^2 + y_e^2) sinc(th_e) + rho3 (2/pi) atan(th_e)``."""

    def __init__(self, scenarios, m: BatchMeasurement, exact: bool = False):
        rho = [sc.tracking.rho for sc in scenarios]
        self.exact = exact  # the C library's atan (measure.atan_into)
        self.k1 = _col(r[0] * TWO_OVER_PI for r in rho)  # rho1 * TWO_OVER_PI, as a run does
        self.k2 = _col(sc.tracking.rho[1] * sc.reference.v for sc in scenarios)  # rho2 v_r
        self.k3 = _col(r[2] * TWO_OVER_PI for r in rho)
        self._s = Scratch(m.n)
        self._t = np.empty(m.n)

    def __call__(self, m: BatchMeasurement, v_c, w_c) -> None:
        s, t = self._s, self._t
        xe, ye, the = m.x_e, m.y_e, m.theta_e
        np.cos(the, out=v_c)
        np.multiply(m.v_r, v_c, out=v_c)
        atan_into(xe, t, self.exact)
        np.multiply(self.k1, t, out=t)
        np.add(v_c, t, out=v_c)
        # w_c = (w_r + ((k2 y_e) / ((1 + x_e^2) + y_e^2)) sinc(th_e)) + k3 atan(th_e)
        np.multiply(xe, xe, out=w_c)
        np.add(1.0, w_c, out=w_c)
        np.multiply(ye, ye, out=t)
        np.add(w_c, t, out=w_c)
        np.multiply(self.k2, ye, out=t)
        np.divide(t, w_c, out=w_c)
        sinc_into(the, t, s)
        np.multiply(w_c, t, out=w_c)
        np.add(m.omega_r, w_c, out=w_c)
        atan_into(the, t, self.exact)
        np.multiply(self.k3, t, out=t)
        np.add(w_c, t, out=w_c)


class KanayamaLaw:
    """Kanayama et al. of N runs: ``v = v_r cos th_e + Kx x_e``,
    ``w = w_r + v_r (Ky y_e + Kth sin th_e)``."""

    def __init__(self, scenarios, m: BatchMeasurement, exact: bool = False):
        rho = [sc.tracking.rho for sc in scenarios]
        self.kx, self.ky, self.kth = (_col(r[i] for r in rho) for i in range(3))
        self._t = np.empty(m.n)

    def __call__(self, m: BatchMeasurement, v_c, w_c) -> None:
        t = self._t
        np.cos(m.theta_e, out=v_c)
        np.multiply(m.v_r, v_c, out=v_c)
        np.multiply(self.kx, m.x_e, out=t)
        np.add(v_c, t, out=v_c)
        np.multiply(self.ky, m.y_e, out=w_c)
        np.sin(m.theta_e, out=t)
        np.multiply(self.kth, t, out=t)
        np.add(w_c, t, out=w_c)
        np.multiply(m.v_r, w_c, out=w_c)
        np.add(m.omega_r, w_c, out=w_c)


BATCH_LAWS = {"paper": PaperLaw, "kanayama": KanayamaLaw}
assert set(BATCH_LAWS) == set(TRACKING_LAWS)


#: ``anti_windup`` variants with a vectorized form (the aware ones: :mod:`wmr.batch.aware`,
#: for the torque source only; a DC motor's speed-dependent range runs per run).
BATCH_ANTI_WINDUP = ("none", "conditional", "back-calculation")


def vectorizable(sc) -> bool:
    """Whether ``sc``'s controller has a vectorized form: the paper's, a built-in observer,
    (trajectory mode) a built-in law, and ``anti_windup = "none"`` or, on the torque source,
    one of the aware variants (either allocation)."""
    aw = sc.controller.anti_windup
    return (
        sc.controller.kind == "paper"
        and aw in BATCH_ANTI_WINDUP
        and (aw == "none" or sc.actuator.kind == "torque")
        and observers.has_batch_form(sc.observer.kind)
        and (sc.mode == "velocity" or sc.tracking.law in BATCH_LAWS)
    )


class PaperBatch:
    """:class:`~wmr.control.paper_controller.PaperController` of N runs (one structure), for their
    nominal robots ``robots``. ``arrays`` holds the :data:`~wmr.control.paper_controller.SIGNALS`;
    ``exact``: the C library's arctan in the law (:func:`wmr.batch.measure.atan_into`)."""

    signals = SIGNALS

    def __init__(self, scenarios, robots, m: BatchMeasurement, exact: bool = False):
        n = m.n
        self.scenarios = scenarios
        self.robots = robots
        dt = scenarios[0].control_dt
        self.half_dt = 0.5 * dt
        self.inv_dt = 1.0 / dt
        self.kp_v, self.kp_w = (_col(sc.gains.kp[i] for sc in scenarios) for i in range(2))
        self.kd_v, self.kd_w = (_col(sc.gains.kd[i] for sc in scenarios) for i in range(2))
        self.half_r = _col(0.5 * r.r for r in robots)
        self.inv_R = _col(1.0 / r.R for r in robots)
        self.obs_v = make_batch_observer(scenarios, robots, 0, dt)
        self.obs_w = make_batch_observer(scenarios, robots, 1, dt)
        traj = m.mode == "trajectory"
        law = BATCH_LAWS[scenarios[0].tracking.law] if traj else None
        self.law = law(scenarios, m, exact) if law is not None else None
        a = {name: np.zeros(n) for name in self.signals}
        self.arrays = a
        (
            self.v_d,
            self.w_d,
            self.rate_v,
            self.rate_w,
            self.e_v,
            self.de_v,
            self.e_w,
            self.de_w,
            self.tau_v,
            self.tau_w,
            self.dh_v,
            self.dh_w,
        ) = (a[k] for k in SIGNALS)
        self.de_v_prev = np.zeros(n)
        self.de_w_prev = np.zeros(n)
        self.vd_prev = np.zeros(n)
        self.wd_prev = np.zeros(n)
        self.tau_r = np.zeros(n)
        self.tau_l = np.zeros(n)
        self._t = np.empty(n)
        self._first = True
        # the per-step loops' operands, built once (the arrays are updated in place)
        self._rates = ((self.v_d, self.vd_prev, self.rate_v), (self.w_d, self.wd_prev, self.rate_w))
        self._channels = (
            (
                self.obs_v,
                self.e_v,
                self.de_v,
                self.de_v_prev,
                self.tau_v,
                self.dh_v,
                self.kp_v,
                self.kd_v,
            ),
            (
                self.obs_w,
                self.e_w,
                self.de_w,
                self.de_w_prev,
                self.tau_w,
                self.dh_w,
                self.kp_w,
                self.kd_w,
            ),
        )

    def metadata(self, i: int) -> dict:
        """Run i's ``controller`` metadata, as its single run records it."""
        sc = self.scenarios[i]
        out = {
            "name": PaperController.name,
            "observer": sc.observer.kind,
            "anti_windup": sc.controller.anti_windup,
        }
        if sc.controller.aware:
            out["allocation"] = sc.controller.allocation
        if sc.mode == "trajectory":
            out["law"] = sc.tracking.law
        return out

    def reset(self, m: BatchMeasurement) -> None:
        for arr in (*self.arrays.values(), self.de_v_prev, self.de_w_prev):
            arr.fill(0.0)
        if self.law is None:  # velocity mode: the reference's rates are constants
            np.copyto(self.rate_v, m.v_ref_rate)
            np.copyto(self.rate_w, m.omega_ref_rate)
        self._first = True

    def _errors(self, m: BatchMeasurement, first: bool) -> None:
        """The commanded velocities (and, from the law, their backward-difference rates) and
        the velocity errors ``e' = v - v_c`` of this step, in place."""
        if self.law is not None:
            self.law(m, self.v_d, self.w_d)
            if first:
                np.copyto(self.vd_prev, self.v_d)
                np.copyto(self.wd_prev, self.w_d)
            for cmd, prev, rate in self._rates:
                np.subtract(cmd, prev, out=rate)
                np.multiply(rate, self.inv_dt, out=rate)
                np.copyto(prev, cmd)
        else:
            np.copyto(self.v_d, m.v_ref)
            np.copyto(self.w_d, m.omega_ref)
        np.subtract(m.v, self.v_d, out=self.de_v)
        np.subtract(m.omega, self.w_d, out=self.de_w)

    def _wheels(self, tau_r, tau_l) -> None:
        """``tau_{r,l} = (r/2) (tau_v +- tau_w / R)`` [N m], into ``tau_r``, ``tau_l``."""
        t = self._t
        np.multiply(self.tau_w, self.inv_R, out=t)
        np.add(self.tau_v, t, out=tau_r)
        np.multiply(self.half_r, tau_r, out=tau_r)
        np.subtract(self.tau_v, t, out=tau_l)
        np.multiply(self.half_r, tau_l, out=tau_l)

    def compute(self, m: BatchMeasurement):
        t = self._t
        first = self._first
        self._errors(m, first)
        for obs, e, de, de_prev, tau, dh, kp, kd in self._channels:
            if first:
                obs.reset(de, dh)
            else:
                np.add(de_prev, de, out=t)  # e += (dt/2) (e'_prev + e')
                np.multiply(self.half_dt, t, out=t)
                np.add(e, t, out=e)
                obs.step(tau, de_prev, de, dh)  # the last step's update, this step's estimate
            np.copyto(de_prev, de)
            np.multiply(kp, e, out=tau)  # eq. 22: tau = delta_hat - (kp e + kd e')
            np.multiply(kd, de, out=t)
            np.add(tau, t, out=tau)
            np.subtract(dh, tau, out=tau)
        self._first = False
        self._wheels(self.tau_r, self.tau_l)
        return self.tau_r, self.tau_l
