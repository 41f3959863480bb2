"""The MuJoCo plant for N runs at once, on MuJoCo's own thread-pool batch
(``mujoco.batch.Batch``: one model, nsim simulations, per-simulation model fields).

The semantics are those of :class:`wmr.plants.mujoco.MujocoPlant`, simulation by simulation:

* the scene of the scenario (without the drawn reference path, which never collides) and,
  per distinct robot and actuator, the single plant's own construction (:class:`MujocoPlant`
  on that robot's model, :mod:`wmr.batch.robots`: autoreset disabled, the motors' ctrlrange
  from ``[actuator]``, the nominal robot); the model fields in which a run's model differs
  from the first run's are expanded per simulation (``Batch.expand``);
* a persistent batch stepped with ``stage = mjSTAGE_VEL``: each simulation's ``mj_step`` is
  then its integration followed by the position and velocity stages at the new state (the
  single plant's ``mj_step2`` then ``mj_step1``), so the sensors read the state after the
  step; MuJoCo documents the batch bit-identical to a loop over one MjData per simulation;
* the disturbance wrench on the chassis as the exact step mean of each run's disturbance
  (``(F1(t + h) - F1(t)) / h``) along the body axes, in ``xfrc_applied``, every substep;
* payload events: the chassis' mass per simulation, ``mj_setConst`` for it, its state kept;
* the envelope (speed, yaw rate, tilt, height) per run every step, MuJoCo's warning counters
  per run every poll; a run outside it (or one MuJoCo raises in) is taken out of the batch.
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import mujoco
import numpy as np
from mujoco import batch as mjb

from wmr import model as M
from wmr.batch.ideal import event_steps, refused_payloads
from wmr.batch.measure import atan2_into
from wmr.batch.robots import RobotModels
from wmr.batch.signals import batch_channels
from wmr.errors import ConfigError
from wmr.plants import mujoco as MP
from wmr.plants.mujoco import MujocoPlant
from wmr.plants.scene import arena_for, scene_for

TWO_PI = 2.0 * math.pi
_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)


class MujocoBatch:
    """N MuJoCo plants stepped together on ``nthread`` threads (None: every core).

    Attributes: per-run arrays of the state (as the single plant's attributes), ``robots``,
    ``lo, hi``, ``bad``, plus ``encoders``: ``(r / 2, r / (2 R))`` per run (odometry)."""

    name = "mujoco"
    extra_signals = MujocoPlant.RAW_SIGNALS

    def __init__(self, scenarios, nthread: int | None = None):
        n = self.n = len(scenarios)
        sc0 = scenarios[0]
        self.scenarios = scenarios
        self.dt = sc0.control_dt
        arena = replace(arena_for(sc0), path=None)  # drawn markers never collide

        def compile_fn(spec):
            return scene_for(replace(sc0, robot=spec), arena=arena)

        models = RobotModels(compile_fn, sc0.robot)
        variants = [models.variant(sc.robot) for sc in scenarios]
        self.models_compiled = models.compiled
        # the single plant of run 0 (autoreset off, its motors, sensors, substeps)
        p0 = self._p0 = MujocoPlant(
            copy.copy(models.base),
            sc0.control_dt,
            velocity_source=sc0.mujoco.velocity_source,
            actuator=sc0.actuator,
        )
        self.substeps = p0.substeps
        self._h = p0._h
        self.batch = b = mjb.Batch(
            p0.model, n, nthread=0 if nthread is None else nthread, persistent=True
        )
        by_variant: dict = {}
        for i, v in enumerate(variants):
            by_variant.setdefault(id(v), (v, []))[1].append(i)
        for v, idx in by_variant.values():  # the robot's model fields, per simulation
            for field, values in v.fields.items():
                try:
                    b.expand(field)[idx] = values
                except ValueError as exc:
                    raise ConfigError(
                        f"robot: the runs' robots differ in {field}, which "
                        f"MuJoCo's batch cannot vary per run ({exc})"
                    ) from None
        self._configure_actuators(scenarios)
        self._models = [v.model if v.model is not None else models.base for v in variants]
        self.robots = [v.robot for v in variants]
        limits = [sc.actuator.build().torque_range() for sc in scenarios]
        self.lo = np.array([lo for lo, _ in limits])
        self.hi = np.array([hi for _, hi in limits])
        self.encoders = (
            np.array([0.5 * r.r for r in self.robots]),  # as MujocoPlant's
            np.array([r.r / (2.0 * r.R) for r in self.robots]),
        )
        self._chassis = p0._chassis
        mass = b.expanded("body_mass")
        self._mass0 = (
            np.full(n, p0._chassis_mass0) if mass is None else mass[:, self._chassis].copy()
        )
        self._use_body = p0._use_body
        self._refused = refused_payloads(scenarios, self._mass0, floor=mujoco.mjMINVAL)
        self._events = event_steps(scenarios, self.dt)
        self._event_at = sorted({int(k) for steps, _ in self._events for k in steps})
        self._payload = np.zeros(n)
        sig_v, sig_w = batch_channels(scenarios)
        self._mean_v, self._mean_w = _StepMean(sig_v, n), _StepMean(sig_w, n)
        self._disturbed = not (sig_v.zero and sig_w.zero)
        # live views of the batch
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self._xfrc = b.bind("xfrc_applied")[:, self._chassis]
        self._xmat = b.bind("xmat")[:, self._chassis]
        # (force component, heading column) and (torque component, body z column) views of
        # the row-major xmat: heading = its column 0, body z = its column 2
        f, xm = self._xfrc, self._xmat
        self._wrench_cols = (
            [(f[:, j], xm[:, c]) for j, c in ((0, 0), (1, 3), (2, 6))],
            [(f[:, j], xm[:, c]) for j, c in ((3, 2), (4, 5), (5, 8))],
        )
        sd = b.bind("sensordata")
        ip, iq, iv = p0._i_pos, p0._i_quat, p0._i_vel
        col = lambda i: sd[:, i]  # noqa: E731
        self._x_s, self._y_s, self._z_s = col(ip), col(ip + 1), col(ip + 2)
        self._q = tuple(col(iq + i) for i in range(4))
        self._wr_s, self._wl_s = col(p0._i_wr), col(p0._i_wl)
        self._vb_s, self._wb_s, self._vlat_s = col(iv), col(p0._i_gyro + 2), col(iv + 1)
        self._act_r, self._act_l = p0._act_r, p0._act_l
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
            self._yaw_raw,
            self._yaw,
        ) = (np.zeros(n) for _ in range(11))
        self._t1, self._t2 = np.zeros(n), np.zeros(n)
        self._ids = None  # the simulations stepped (None: all)
        self._dead = np.zeros(n, dtype=bool)
        self._k = 0
        self._next = 0
        self.bad = None

    # -- the batch plant interface --------------------------------------------------------------

    def extra_arrays(self) -> dict:
        """The raw MuJoCo signals a single run records (live views of the sensor data)."""
        return dict(
            zip(
                MujocoPlant.RAW_SIGNALS,
                (self._wr_s, self._wl_s, self._vb_s, self._wb_s, self._vlat_s, self._z_s),
                strict=True,
            )
        )

    def reset(self, poses, v0, w0) -> None:
        b = self.batch
        self._dead.fill(False)  # every run live again, every simulation stepped
        self._ids = None
        self._k = 0
        self._next = 0
        loaded = np.flatnonzero(self._payload).astype(np.int32)
        if len(loaded):  # the payloads of an earlier run taken off (MujocoPlant.reset)
            b.expand("body_mass")[loaded, self._chassis] = self._mass0[loaded]
            self._call(b.set_const, loaded)
        self._payload.fill(0.0)
        b.reset(stage=_NONE)
        p = self._p0  # joint addresses: the same in every simulation
        for i, m in enumerate(self._models):  # MujocoPlant.reset, per simulation
            x, y, th = float(poses[0][i]), float(poses[1][i]), float(poses[2][i])
            v, w = float(v0[i]), float(w0[i])
            self.qpos[i] = M.initial_qpos(m, x, y, th)
            dof = m.jnt_dofadr[p._free]
            qv = self.qvel[i]
            qv[dof : dof + 6] = (v * math.cos(th), v * math.sin(th), 0.0, 0.0, 0.0, w)
            R, r = self.robots[i].R, self.robots[i].r
            qv[m.jnt_dofadr[p._jr]] = (v + w * R) / r
            qv[m.jnt_dofadr[p._jl]] = (v - w * R) / r
        self.ctrl[:] = 0.0
        self.bad = None if self._refused is None else self._refused.copy()
        self._call(b.forward)
        self._mean_v.start(0.0)
        self._mean_w.start(0.0)
        self._apply_disturbance(0.0)
        np.copyto(self._yaw_raw, poses[2])
        np.copyto(self.theta, poses[2])
        self._measure()

    def _configure_actuators(self, scenarios) -> None:
        """Each run's motors as MujocoPlant._configure_actuators makes them: torque limited to
        ``+-torque_limit`` (ctrlrange) or unlimited; run 0's are the batch model's."""
        p0 = self._p0
        base = [
            (bool(p0.model.actuator_ctrllimited[a]), tuple(p0.model.actuator_ctrlrange[a]))
            for a in (p0._act_r, p0._act_l)
        ]
        limited = ranges = None
        for i, sc in enumerate(scenarios):
            spec = sc.actuator
            for k, a in enumerate((p0._act_r, p0._act_l)):
                want = (
                    spec.limited,
                    (-spec.torque_limit, spec.torque_limit) if spec.limited else base[k][1],
                )
                if want == base[k]:
                    continue
                if limited is None:
                    limited = self.batch.expand("actuator_ctrllimited")
                    ranges = self.batch.expand("actuator_ctrlrange")
                limited[i, a] = want[0]
                ranges[i, a] = want[1]

    def _apply_disturbance(self, t: float) -> None:
        """The wrench on the chassis for the physics step from ``t`` (world frame): the step
        means ``-mean_v`` along the heading, ``-mean_w`` about the body z axis; d_v, d_w at
        ``t`` recorded (MujocoPlant._apply_disturbance, per simulation)."""
        h = self._h
        neg_v = self._mean_v.advance(t, h, self.d_v)
        neg_w = self._mean_w.advance(t, h, self.d_w)
        heading, body_z = self._wrench_cols
        for out, col in heading:
            np.multiply(neg_v, col, out=out)
        for out, col in body_z:
            np.multiply(neg_w, col, out=out)

    def _due_events(self, k: int) -> None:
        """Payload events of step ``k``: the chassis gets heavier in the runs concerned;
        ``mj_setConst`` for them, their state kept, the forward pass redone
        (MujocoPlant._add_mass)."""
        due = np.zeros(self.n, dtype=bool)
        for steps, masses in self._events:
            now = (steps == k) & ~self._dead
            if now.any():
                self._payload[now] += masses[now]
                due |= now
        self._next += 1
        if not due.any():
            return
        ids = np.flatnonzero(due).astype(np.int32)
        b = self.batch
        mass = b.expand("body_mass")
        mass[ids, self._chassis] = self._mass0[ids] + self._payload[ids]
        qpos, qvel = self.qpos[ids].copy(), self.qvel[ids].copy()
        self._call(b.set_const, ids)
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self._call(b.forward, ids)

    def _call(self, fn, ids=None, **kw) -> None:
        """A batch call; the simulations MuJoCo raises in are taken out (``bad``)."""
        try:
            fn(ids, **kw)
        except mjb.SimulationError as exc:
            self._flag(exc.ids)

    def _flag(self, ids) -> None:
        if self.bad is None:
            self.bad = np.zeros(self.n, dtype=bool)
        self.bad[ids] = True

    def step(self, u_r, u_l) -> None:
        """Hold the actuator inputs ``u_r, u_l`` (arrays of N [N m]) over one control step."""
        self.bad = None
        if self._next < len(self._event_at) and self._event_at[self._next] == self._k:
            self._due_events(self._k)
        ctrl = self.ctrl
        ctrl[:, self._act_r] = u_r
        ctrl[:, self._act_l] = u_l
        ids = self._ids
        self._call(self.batch.step, ids, stage=_VEL)
        if self.substeps > 1:
            k0 = self._k * self.substeps
            for j in range(1, self.substeps):
                if self._disturbed:
                    self._apply_disturbance((k0 + j) * self._h)
                self._call(self.batch.step, ids, stage=_VEL)
        self._k += 1
        if self._disturbed:
            self._apply_disturbance(self._k * self.dt)
        self._measure()

    def _measure(self) -> None:
        """The runs' measurements from their sensors (MujocoPlant._measure, per run), and the
        envelope: speed, yaw rate, tilt, height (NaN fails every comparison)."""
        np.copyto(self.x, self._x_s)
        np.copyto(self.y, self._y_s)
        qw, qx, qy, qz = self._q
        t1, t2, yaw = self._t1, self._t2, self._yaw
        # yaw = atan2(2 (qw qz + qx qy), 1 - 2 (qy^2 + qz^2))
        np.multiply(qw, qz, out=t1)
        np.multiply(qx, qy, out=t2)
        np.add(t1, t2, out=t1)
        np.multiply(t1, 2.0, out=t1)
        np.multiply(qy, qy, out=t2)
        np.multiply(qz, qz, out=yaw)
        np.add(t2, yaw, out=t2)
        np.multiply(t2, 2.0, out=t2)
        np.subtract(1.0, t2, out=t2)
        atan2_into(t1, t2, yaw, exact=True)  # the C library's, as a single run
        # theta += remainder(yaw - yaw_raw, 2 pi): the unwrap (exact: rint(d / 2 pi) is 0 or
        # +-1 for |d| < 3 pi, and then d -+ 2 pi is exact)
        np.subtract(yaw, self._yaw_raw, out=t1)
        np.divide(t1, TWO_PI, out=t2)
        np.rint(t2, out=t2)
        np.multiply(t2, TWO_PI, out=t2)
        np.subtract(t1, t2, out=t1)
        np.add(self.theta, t1, out=self.theta)
        self._yaw_raw, self._yaw = yaw, self._yaw_raw
        np.copyto(self.wheel_speed_r, self._wr_s)
        np.copyto(self.wheel_speed_l, self._wl_s)
        if self._use_body:
            np.copyto(self.v, self._vb_s)
            np.copyto(self.omega, self._wb_s)
        else:  # wheel-encoder odometry
            half_r, r_over_2R = self.encoders
            np.add(self._wr_s, self._wl_s, out=self.v)
            np.multiply(half_r, self.v, out=self.v)
            np.subtract(self._wr_s, self._wl_s, out=self.omega)
            np.multiply(r_over_2R, self.omega, out=self.omega)
        self._envelope()

    def _envelope(self) -> None:
        t1, t2, dead = self._t1, self._t2, self._dead
        _, qx, qy, _ = self._q
        np.multiply(self._vb_s, self._vb_s, out=t1)
        np.subtract(t1, MP._V2, out=t1)  # <= 0 inside
        np.multiply(self._wb_s, self._wb_s, out=t2)
        np.subtract(t2, MP._W2, out=t2)
        np.maximum(t1, t2, out=t1)
        np.multiply(qx, qx, out=t2)
        np.multiply(qy, qy, out=self._yaw)
        np.add(t2, self._yaw, out=t2)
        np.subtract(t2, MP._TILT_Q2, out=t2)
        np.maximum(t1, t2, out=t1)
        np.subtract(MP._FLOOR_Z, self._z_s, out=t2)  # floor - z <= 0 inside
        np.maximum(t1, t2, out=t1)
        if self._ids is not None:
            np.copyto(t1, 0.0, where=dead)
        if not t1.max() <= 0.0:
            bad = ~(t1 <= 0.0) & ~dead
            if bad.any():
                self._flag(bad)

    def poll(self):
        """Runs with a MuJoCo warning (contact or constraint buffers full, bad qacc, ...): a
        bool array, or None."""
        # Batch.warning is (nsim, mjNWARNING, 2) of mjWarningStat (lastinfo, number)
        w = self.batch.warning[:, self._p0._poll_warnings, 1]
        hit = (w != 0).any(axis=1) & ~self._dead
        return hit if hit.any() else None

    def deactivate(self, ids) -> None:
        """Stop stepping the simulations ``ids`` (they diverged)."""
        self._dead[ids] = True
        live = np.flatnonzero(~self._dead).astype(np.int32)
        self._ids = live if len(live) < self.n else None

    def metadata(self, i: int) -> dict:
        """Run i's plant metadata, as its single plant's (its warnings from the batch)."""
        meta = self._p0.metadata()
        w = self.batch.warning[i]
        meta["mujoco_warnings"] = {
            name: int(w[j, 1]) for j, name in enumerate(MP._WARNINGS) if w[j, 1]
        }
        return meta

    def close(self) -> None:
        pass


class _StepMean:
    """One channel's disturbance over physics steps: ``d`` and ``F1`` at the current time,
    and minus the exact mean over the next step, ``-(F1(t + h) - F1(t)) / h`` (floats for a
    channel shared by all runs, arrays of N otherwise)."""

    def __init__(self, sig, n: int):
        self.sig = sig
        self._d0, self._f0, self._d1, self._f1 = (np.zeros(n) for _ in range(4))
        self._f2 = np.zeros(n)
        self._neg = np.zeros(n)
        self.d = self.f = 0.0

    def start(self, t: float) -> None:
        sig = self.sig
        if sig.zero:
            return
        if sig.shared is not None:
            self.d, self.f, _ = sig.shared.eval(t)
        else:
            sig.eval(t, self._d0, self._f0, self._f2)

    def advance(self, t: float, h: float, d_out):
        """Record d(t) into ``d_out``; return minus the mean over [t, t + h]."""
        sig = self.sig
        if sig.zero:
            d_out.fill(0.0)
            return 0.0
        if sig.shared is not None:
            d1, f1, _ = sig.shared.eval(t + h)
            d_out.fill(self.d)
            neg = -((f1 - self.f) / h)
            self.d, self.f = d1, f1
            return neg
        sig.eval(t + h, self._d1, self._f1, self._f2)
        np.copyto(d_out, self._d0)
        neg = self._neg
        np.subtract(self._f1, self._f0, out=neg)
        np.divide(neg, h, out=neg)
        np.negative(neg, out=neg)
        self._d0, self._d1 = self._d1, self._d0
        self._f0, self._f1 = self._f1, self._f0
        return neg
