"""The saturation-aware paper controller (``anti_windup = "conditional"`` or
``"back-calculation"``, either ``allocation``) on arrays of N runs, for the torque source.

:mod:`wmr.control.anti_windup` computes one run with scalar branches; here every branch is computed
for all runs and the run's own branch selected per element (``np.copyto(..., where=)``, ``add(...,
where=)``), with the same operations in the same order on the same floats, so each run equals
its single run bit for bit wherever the paper controller of
:class:`~wmr.batch.control.PaperBatch` does:

* the observer input: the channel demand after an unlimited step, else the applied channel
  forces ``((tau_r,a + tau_l,a) / r, R (tau_r,a - tau_l,a) / r)``;
* the integral over a limited step: back-calculation's ``e + (de + (dt (tau - tau_a)) / (kp
  T_t))``, or conditional's ``e + de`` only where ``(tau - tau_a) de >= 0``;
* the fit of the demand into ``[lo, hi]`` (:func:`wmr.control.anti_windup.fit`): the common factor
  (``scale`` runs; 1 for ``per-wheel`` runs), then the clip. It is applied to every run: an
  unlimited demand comes out of it unchanged (factor 1, exact, and no clip), which is the
  single run's unlimited command. The torque source's range ``[-L, L]`` (``L > 0``) always
  contains zero, so :func:`~wmr.control.anti_windup.fit`'s excluded-wheel branch never applies; it
  is kept as a constant mask all the same. A DC motor (a range that moves with the wheel speed)
  has no vectorized form here: its runs go per run (:func:`wmr.batch.control.vectorizable`).
"""

from __future__ import annotations

import numpy as np

from wmr.batch.control import PaperBatch, _col
from wmr.batch.measure import BatchMeasurement
from wmr.control.anti_windup import DEMAND_SIGNALS, bleed_gain
from wmr.control.paper_controller import SIGNALS


class AwareBatch(PaperBatch):
    """:func:`wmr.control.anti_windup.build`'s controller of N runs (one ``anti_windup`` variant;
    the allocation and every number may differ per run). ``arrays`` adds the demand
    :data:`~wmr.control.anti_windup.DEMAND_SIGNALS` [N m] to the paper controller's signals."""

    signals = SIGNALS + DEMAND_SIGNALS

    def __init__(self, scenarios, robots, m: BatchMeasurement, exact: bool = False):
        super().__init__(scenarios, robots, m, exact)
        n = m.n
        sc0 = scenarios[0]
        assert all(sc.actuator.kind == "torque" for sc in scenarios)
        self.back = sc0.controller.anti_windup == "back-calculation"
        dt = sc0.control_dt
        self.dt = dt
        self.bc_v, self.bc_w = (
            _col(bleed_gain(sc.gains.kp[i], sc.gains.kd[i], dt) for sc in scenarios)
            for i in range(2)
        )
        self.inv_r = _col(1.0 / r.r for r in robots)
        self.R_over_r = _col(r.R / r.r for r in robots)
        ranges = [sc.actuator.build().torque_range(0.0) for sc in scenarios]
        self.lo = _col(lo for lo, _ in ranges)
        self.hi = _col(hi for _, hi in ranges)
        # fit's common factor: scale runs, wheels whose range contains zero (always, here)
        self.no_factor = np.array(
            [sc.controller.allocation != "scale" for sc in scenarios], dtype=bool
        ) | ~((self.lo < 0.0) & (self.hi > 0.0))
        self.t_r = self.arrays[DEMAND_SIGNALS[0]]
        self.t_l = self.arrays[DEMAND_SIGNALS[1]]
        self.limited = np.zeros(n, dtype=bool)  # the fit changed the demand, last step
        self._unl = np.empty(n, dtype=bool)
        self._lim_prev = np.empty(n, dtype=bool)
        self._mask = np.empty(n, dtype=bool)
        self._mask2 = np.empty(n, dtype=bool)
        self._fa = (np.empty(n), np.empty(n))  # applied channel forces
        self._x = np.empty(n)
        self._b = np.empty(n)
        self._s = np.empty(n)
        self._g = np.empty(n)
        self._aware_channels = tuple(
            (*ch, fa, bc)
            for ch, fa, bc in zip(self._channels, self._fa, (self.bc_v, self.bc_w), strict=True)
        )

    def reset(self, m: BatchMeasurement) -> None:
        super().reset(m)
        self.limited.fill(False)

    def _applied_forces(self, m: BatchMeasurement) -> None:
        """The channel forces applied over the last step and whether it ran unlimited (the
        fit left the demand alone and the actuator applied the command exactly)."""
        ta_r, ta_l = m.tau_r_applied, m.tau_l_applied
        fa_v, fa_w = self._fa
        np.add(ta_r, ta_l, out=fa_v)
        np.multiply(fa_v, self.inv_r, out=fa_v)
        np.subtract(ta_r, ta_l, out=fa_w)
        np.multiply(fa_w, self.R_over_r, out=fa_w)
        unl, mask = self._unl, self._mask
        np.logical_not(self.limited, out=unl)
        np.equal(ta_r, self.tau_r, out=mask)  # self.tau_{r,l}: the last step's command
        np.logical_and(unl, mask, out=unl)
        np.equal(ta_l, self.tau_l, out=mask)
        np.logical_and(unl, mask, out=unl)
        np.logical_not(unl, out=self._lim_prev)

    def compute(self, m: BatchMeasurement):
        t, x, b, mask = self._t, self._x, self._b, self._mask
        first = self._first
        self._errors(m, first)
        if not first:
            self._applied_forces(m)
        unl = self._unl
        for obs, e, de, de_prev, tau, dh, kp, kd, fa, bc in self._aware_channels:
            if first:
                obs.reset(de, dh)
            else:
                np.add(de_prev, de, out=t)  # the increment (dt/2) (e'_prev + e')
                np.multiply(self.half_dt, t, out=t)
                np.subtract(tau, fa, out=x)  # demand beyond what was applied
                if self.back:  # limited: e + (inc + (dt x) / (kp T_t))
                    np.multiply(self.dt, x, out=b)
                    np.multiply(b, bc, out=b)
                    np.add(t, b, out=b)
                    np.copyto(t, b, where=self._lim_prev)
                    np.add(e, t, out=e)
                else:  # conditional: limited, the increment only where x inc >= 0
                    np.multiply(x, t, out=b)
                    np.greater_equal(b, 0.0, out=mask)
                    np.logical_or(mask, unl, out=mask)
                    np.add(e, t, out=e, where=mask)
                np.copyto(fa, tau, where=unl)  # the observer's input: the demand if unlimited
                obs.step(fa, de_prev, de, dh)
            np.copyto(de_prev, de)
            np.multiply(kp, e, out=tau)  # eq. 22: the demand tau = delta_hat - (kp e + kd e')
            np.multiply(kd, de, out=t)
            np.add(tau, t, out=tau)
            np.subtract(dh, tau, out=tau)
        self._first = False
        self._wheels(self.t_r, self.t_l)
        self._fit()
        return self.tau_r, self.tau_l

    def _fit(self) -> None:
        """``self.tau_{r,l}`` = :func:`wmr.control.anti_windup.fit` of the demand ``t_{r,l}``;
        ``limited``: where the demand was outside ``[lo, hi]``."""
        lo, hi = self.lo, self.hi
        s, g, mask, mask2 = self._s, self._g, self._mask, self._mask2
        lim = self.limited
        mask.fill(True)  # lo <= t <= hi on both wheels (NaN: limited), else limited
        for tw in (self.t_r, self.t_l):
            np.greater_equal(tw, lo, out=mask2)
            np.logical_and(mask, mask2, out=mask)
            np.less_equal(tw, hi, out=mask2)
            np.logical_and(mask, mask2, out=mask)
        np.logical_not(mask, out=lim)
        s.fill(1.0)  # the common factor: min(1, f_r, f_l), f = hi / t above, lo / t below
        for tw in (self.t_r, self.t_l):
            g.fill(1.0)
            np.less(tw, lo, out=mask)
            np.divide(lo, tw, out=g, where=mask)
            np.greater(tw, hi, out=mask)
            np.divide(hi, tw, out=g, where=mask)
            np.minimum(s, g, out=s)  # (if f < s: s = f)
        np.copyto(s, 1.0, where=self.no_factor)
        for tw, out in ((self.t_r, self.tau_r), (self.t_l, self.tau_l)):
            np.multiply(tw, s, out=out)
            np.less(out, lo, out=mask)  # hi if t > hi else (lo if t < lo else t)
            np.greater(out, hi, out=mask2)
            np.copyto(out, lo, where=mask)
            np.copyto(out, hi, where=mask2)


def make_batch_controller(scenarios, robots, m: BatchMeasurement, exact: bool = False):
    """The vectorized paper controller of ``scenarios`` (one structure,
    :func:`wmr.batch.control.vectorizable`): :class:`~wmr.batch.control.PaperBatch` for
    ``anti_windup = "none"``, :class:`AwareBatch` for the aware variants."""
    if scenarios[0].controller.aware:
        return AwareBatch(scenarios, robots, m, exact)
    return PaperBatch(scenarios, robots, m, exact)
