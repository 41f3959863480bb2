"""The paper's ideal model for N runs at once: :class:`wmr.plants.ideal.IdealPlant`'s exact
zero-order-hold step on arrays of N.

Per control step (the formulas of ``IdealPlant.step``, same operations, same order): the
channel forces of the held wheel torques, the exact increments of v, omega, the arc length and
the heading over the step, the disturbance entering through its closed-form antiderivatives
(:mod:`wmr.batch.signals`), the state envelope, the arc step of the pose and the wheel speeds.
Payload events (per run: their own times and masses, the same number in every run) change the
runs' true ``m_v`` at their steps. Every array is preallocated; a step allocates nothing.
"""

from __future__ import annotations

import math

import numpy as np

from wmr.batch.measure import Scratch, arc_into
from wmr.batch.signals import batch_channels
from wmr.errors import ConfigError
from wmr.plants.ideal import SPEED_ENVELOPE, YAW_RATE_ENVELOPE


def event_steps(scenarios, dt: float):
    """Per payload event (in time order): the control step at which it acts in each run
    (``ceil(time / dt - 1e-9)``, as :class:`wmr.plants.base.Plant` schedules it) and its mass
    [kg] in each run, as arrays of N."""
    out = []
    for e in range(len(scenarios[0].events)):
        steps = np.array([int(math.ceil(sc.events[e].time / dt - 1e-9)) for sc in scenarios])
        masses = np.array([float(sc.events[e].mass) for sc in scenarios])
        out.append((steps, masses))
    return out


def refused_payloads(scenarios, base_masses, floor: float = 0.0):
    """The runs (a bool array, or None if none) whose payload events leave ``base_masses``
    (per run, kg) at or below ``floor``, which their single plant refuses (``event.mass``):
    such a run is taken out of the batch from the start, and its rerun alone gives the
    single plant's error (a failed run, not the end of the batch)."""
    out = np.zeros(len(scenarios), dtype=bool)
    for i, (sc, base) in enumerate(zip(scenarios, base_masses, strict=True)):
        total = 0.0
        for ev in sc.events:
            total += ev.mass
            out[i] |= base + total <= floor
    return out if out.any() else None


class IdealBatch:
    """N ideal plants (:class:`~wmr.plants.ideal.IdealPlant`) stepped together.

    Attributes: the state of each run as arrays of N, as the single plant's attributes
    (``x, y, theta, v, omega, wheel_speed_r, wheel_speed_l, d_v, d_w``); ``robots`` the runs'
    nominal models; ``lo, hi`` their torque limits [N m].
    """

    name = "ideal"
    extra_signals: tuple[str, ...] = ()

    def __init__(self, scenarios, robots):
        n = len(scenarios)
        self.n = n
        self.scenarios = scenarios
        self.robots = robots
        for sc in scenarios:
            if sc.actuator.kind != "torque":
                raise ConfigError(
                    f"actuator.kind: the ideal plant has no {sc.actuator.kind!r} model"
                )
        self.dt = scenarios[0].control_dt
        self.m_v = np.array([r.m_v for r in robots])
        self._inv_mv = np.empty(n)
        self._inv_mw = np.array([1.0 / r.m_w for r in robots])
        self._inv_r = np.array([1.0 / r.r for r in robots])
        self._R_over_r = np.array([r.R / r.r for r in robots])
        self._R = np.array([r.R for r in robots])
        limits = [sc.actuator.build().torque_range(0.0) for sc in scenarios]
        self.lo = np.array([lo for lo, _ in limits])
        self.hi = np.array([hi for _, hi in limits])
        self._refused = refused_payloads(scenarios, self.m_v)
        self._events = event_steps(scenarios, self.dt)
        self._event_at = sorted({int(k) for steps, _ in self._events for k in steps})
        self._payload = np.zeros(n)
        self._sig_v, self._sig_w = batch_channels(scenarios)
        (
            self.x,
            self.y,
            self.theta,
            self.v,
            self.omega,
            self.wheel_speed_r,
            self.wheel_speed_l,
            self.d_v,
            self.d_w,
        ) = (np.zeros(n) for _ in range(9))
        self._f1v = self._f2v = self._f1w = self._f2w = 0.0  # set by reset()
        self._f1, self._f2, self._d = np.zeros(n), np.zeros(n), np.zeros(n)
        (self._tau_v, self._tau_w, self._ds, self._dpsi, self._dv, self._dw, self._t1, self._t2) = (
            np.zeros(n) for _ in range(8)
        )
        self._s = Scratch(n)
        # the per-step loop's operands, built once (every array is updated in place)
        self._channels = (
            (self._tau_v, self._inv_mv, self.v, self._ds, self._dv),
            (self._tau_w, self._inv_mw, self.omega, self._dpsi, self._dw),
        )
        self._k = 0
        self._next = 0
        self.bad = None
        self._dead = None

    def extra_arrays(self) -> dict:
        """Plant-specific signals to record: none on the ideal plant."""
        return {}

    def reset(self, poses, v0, w0) -> None:
        """Runs at ``poses`` (three arrays [m, m, rad]) moving at ``v0, w0`` [m/s, rad/s]; every
        run live again."""
        self._dead = None
        self._k = 0
        self._next = 0
        self._payload.fill(0.0)
        np.divide(1.0, self.m_v, out=self._inv_mv)
        np.copyto(self.x, poses[0])
        np.copyto(self.y, poses[1])
        np.copyto(self.theta, poses[2])
        np.copyto(self.v, v0)
        np.copyto(self.omega, w0)
        self._wheel_speeds()
        for sig, d in ((self._sig_v, self.d_v), (self._sig_w, self.d_w)):
            if sig.shared is not None:
                d0, f1, f2 = sig.shared.eval(0.0)
                d.fill(d0)
            else:
                f1, f2 = np.zeros(self.n), np.zeros(self.n)
                sig.eval(0.0, d, f1, f2)
            if sig is self._sig_v:
                self._f1v, self._f2v = f1, f2
            else:
                self._f1w, self._f2w = f1, f2
        self.bad = None if self._refused is None else self._refused.copy()

    def _wheel_speeds(self) -> None:
        t = self._t1
        np.multiply(self.omega, self._R, out=t)  # rolling: (v +- R omega) / r
        np.add(self.v, t, out=self.wheel_speed_r)
        np.multiply(self.wheel_speed_r, self._inv_r, out=self.wheel_speed_r)
        np.subtract(self.v, t, out=self.wheel_speed_l)
        np.multiply(self.wheel_speed_l, self._inv_r, out=self.wheel_speed_l)

    def _due_events(self, k: int) -> None:
        for steps, masses in self._events:
            due = steps == k
            if due.any():
                self._payload[due] += masses[due]
        np.add(self.m_v, self._payload, out=self._t1)
        np.divide(1.0, self._t1, out=self._inv_mv)
        self._next += 1

    def _integrate(self, sig, t1: float, f1_0, f2_0, d_out, dvel, ddist, inv_m):
        """The disturbance's part of the step: ``dvel -= (F1(t1) - F1_0) / m``,
        ``ddist -= (F2(t1) - F2_0 - F1_0 h) / m``; returns ``(F1(t1), F2(t1))`` (floats for a
        channel shared by all runs, else ``f1_0, f2_0`` updated in place)."""
        h, t = self.dt, self._t2
        if sig.shared is not None:  # the same terms in every run: floats, as a single run
            d, f1, f2 = sig.shared.eval(t1)
            np.multiply(inv_m, f1 - f1_0, out=t)
            np.subtract(dvel, t, out=dvel)
            np.multiply(inv_m, f2 - f2_0 - f1_0 * h, out=t)
            np.subtract(ddist, t, out=ddist)
            d_out.fill(d)
            return f1, f2
        d, f1, f2 = self._d, self._f1, self._f2
        sig.eval(t1, d, f1, f2)
        np.subtract(f1, f1_0, out=t)
        np.multiply(t, inv_m, out=t)
        np.subtract(dvel, t, out=dvel)
        np.subtract(f2, f2_0, out=t)
        np.multiply(f1_0, h, out=f1_0)
        np.subtract(t, f1_0, out=t)
        np.multiply(t, inv_m, out=t)
        np.subtract(ddist, t, out=ddist)
        np.copyto(d_out, d)
        np.copyto(f1_0, f1)
        np.copyto(f2_0, f2)
        return f1_0, f2_0

    def step(self, tau_r, tau_l) -> None:
        """Hold ``tau_r, tau_l`` (arrays of N [N m], the applied torques) over one step.
        Runs outside the envelope are flagged in :attr:`bad` (a bool array; None if none)."""
        if self._next < len(self._event_at) and self._event_at[self._next] == self._k:
            self._due_events(self._k)
        h = self.dt
        self._k += 1
        t1 = self._k * h
        mul, add = np.multiply, np.add
        tau_v, tau_w, ds, dpsi, dv, dw, t = (
            self._tau_v,
            self._tau_w,
            self._ds,
            self._dpsi,
            self._dv,
            self._dw,
            self._t1,
        )
        add(tau_r, tau_l, out=tau_v)
        mul(tau_v, self._inv_r, out=tau_v)
        np.subtract(tau_r, tau_l, out=tau_w)
        mul(tau_w, self._R_over_r, out=tau_w)
        for tau, inv_m, vel, dist, dvel in self._channels:
            mul(tau, 0.5, out=t)  # v0 h + 0.5 tau h h / m
            mul(t, h, out=t)
            mul(t, h, out=t)
            mul(t, inv_m, out=t)
            mul(vel, h, out=dist)
            add(dist, t, out=dist)
            mul(tau, h, out=dvel)  # tau h / m
            mul(dvel, inv_m, out=dvel)
        if not self._sig_v.zero:
            self._f1v, self._f2v = self._integrate(
                self._sig_v, t1, self._f1v, self._f2v, self.d_v, dv, ds, self._inv_mv
            )
        if not self._sig_w.zero:
            self._f1w, self._f2w = self._integrate(
                self._sig_w, t1, self._f1w, self._f2w, self.d_w, dw, dpsi, self._inv_mw
            )
        add(self.v, dv, out=self.v)
        add(self.omega, dw, out=self.omega)
        arc_into(self.x, self.y, self.theta, ds, dpsi, self.x, self.y, self.theta, self._s)
        self._wheel_speeds()
        if self._dead is not None:  # runs taken out rest at the origin (no inf, no NaN)
            for a in (self.x, self.y, self.theta, self.v, self.omega):
                np.copyto(a, 0.0, where=self._dead)
        # the envelope (NaN fails the comparison)
        if not (
            np.abs(self.v, out=t).max() <= SPEED_ENVELOPE
            and np.abs(self.omega, out=t).max() <= YAW_RATE_ENVELOPE
        ):
            self.bad = ~(
                (np.abs(self.v) <= SPEED_ENVELOPE) & (np.abs(self.omega) <= YAW_RATE_ENVELOPE)
            )
        else:
            self.bad = None

    def poll(self):
        """Runs in trouble found by a check too costly for every step: none here."""
        return None

    def deactivate(self, ids) -> None:
        """Runs ``ids`` diverged: from now on they are held at rest at the origin (their
        numbers are ignored; the others' are unaffected: every operation is per run)."""
        if self._dead is None:
            self._dead = np.zeros(self.n, dtype=bool)
        self._dead[ids] = True

    def metadata(self, i: int) -> dict:
        return {"plant": self.name}

    def close(self) -> None:
        pass
