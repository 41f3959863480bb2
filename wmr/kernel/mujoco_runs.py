"""N runs of one structure on MuJoCo through the compiled loop (:mod:`wmr.kernel.mujoco_loop`):
each run a :class:`wmr.plants.mujoco.MujocoPlant` of its own (its model, data, sensors,
motors and substeps, built as its single run builds it), stepped by the kernel; MuJoCo's
warning counters are read between calls, as the single loop polls them."""

from __future__ import annotations

import time
from contextlib import contextmanager

import numba
import numpy as np

from wmr.errors import DivergedError
from wmr.kernel import mujoco_loop as KML
from wmr.kernel import mujoco_plant as KMP
from wmr.kernel.mjc import entry_points
from wmr.kernel.runs import Runs
from wmr.plants.mujoco import MujocoPlant, input_cause


def available() -> bool:
    """Whether the compiled MuJoCo loop can run here (MuJoCo's library found)."""
    return entry_points() is not None


class MujocoRuns(Runs):
    """The runs ``scenarios`` on their MuJoCo ``plants`` (built for them; the caller keeps
    them open), their controllers believing ``nominal``; ``nthread``: numba's threads across
    runs (None: numba's default, every core). ``fail``: what failed
    (:data:`wmr.kernel.mujoco_loop.FAIL_TORQUE`, :data:`wmr.kernel.mujoco_plant.FAIL_INPUT`
    or :data:`~wmr.kernel.mujoco_plant.FAIL_ENVELOPE`) and its values; ``warned``: per run the
    DivergedError of a MuJoCo warning found between calls."""

    def __init__(
        self,
        scenarios,
        plants,
        nominal,
        keep=(),
        noise_chunk: int | None = None,
        nthread: int | None = None,
        builtin: bool = True,
    ):
        super().__init__(
            scenarios,
            nominal,
            keep,
            noise_chunk,
            extra=MujocoPlant.RAW_SIGNALS,
            n_metrics=KML.N_M,
            n_fail=6,
            builtin=builtin,
        )
        self.plants = list(plants)
        # the kernel gives MuJoCo today's input: an actuator delay must be the model's own
        if any(p.input_delay != d for p, d in zip(self.plants, self.delay, strict=True)):
            raise ValueError("an actuator delay that the plant's model does not buffer itself")
        self.nthread = nthread
        self.fn = entry_points()
        n = self.n
        self.adr = np.zeros((KMP.N_A, n), dtype=np.int64)
        self.mi = np.zeros((KMP.N_I, n), dtype=np.int64)
        self.mq = np.zeros((KMP.N_Q, n))
        self.mp = self.plant = np.zeros((KMP.N_P, n))
        n_ev = max([len(p._events) for p in self.plants] + [1])
        self.ev_step = np.full((n, n_ev), -1, dtype=np.int64)
        self.ev_payload = np.zeros((n, n_ev))
        width = max(p.model.nq + p.model.nv for p in self.plants)
        self.scratch = np.zeros((n, width))
        for i, p in enumerate(self.plants):
            m, d, b = p.model, p.data, p._chassis
            self.adr[:, i] = (
                m._address,
                d._address,
                d.sensordata.ctypes.data,
                d.ctrl.ctypes.data,
                d.xfrc_applied[b].ctypes.data,
                d.xmat[b].ctypes.data,
                d.qpos.ctypes.data,
                d.qvel.ctypes.data,
                m.body_mass[b:].ctypes.data,
            )
            self.mi[:, i] = (
                p._i_pos,
                p._i_quat,
                p._i_vel,
                p._i_gyro + 2,
                p._i_wr,
                p._i_wl,
                m.nsensordata,
                p._act_r,
                p._act_l,
                m.nu,
                p.substeps,
                int(p._use_body),
                int(p._disturbed),
                m.nq,
                m.nv,
            )
            lo, hi = p.actuator.torque_range(0.0)
            self.mq[:, i] = (p._h, p._half_r, p._r_over_2R, lo, hi, p._chassis_mass0)
            total = 0.0  # the payload after each event, summed as the plant sums it
            for e, (step, mass) in enumerate(p._events):
                total += mass
                self.ev_step[i, e] = step
                self.ev_payload[i, e] = total
        self.lo = self.mq[KMP.Q_LO]
        self.hi = self.mq[KMP.Q_HI]
        self.warned: dict[int, tuple[DivergedError, int]] = {}
        #: wall time spent in the compiled loop so far [s] (the rest of a batch's stepping,
        #: its Python between calls, holds the GIL: ``wmr bench``'s serial share)
        self.kernel_s = 0.0
        self.raw = np.zeros((len(MujocoPlant.RAW_SIGNALS), n))

    def reset(self, poses, velocities) -> None:
        """Every plant reset at ``poses`` (3 x N) moving at ``velocities`` (2 x N) and the
        kernel's state taken from it (:meth:`adopt`); a run whose plant refuses its start is
        stopped at step 0."""
        self.clear()
        self.warned.clear()
        for i, p in enumerate(self.plants):
            try:
                p.reset(tuple(poses[:, i]), float(velocities[0][i]), float(velocities[1][i]))
            except DivergedError:
                self.status[i] = 0
                continue
            self.adopt(i)

    def adopt(self, i: int) -> None:
        """Run ``i``'s kernel state from its plant just reset (the measurement, the unwrapped
        yaw, the disturbance's chain of step means)."""
        p = self.plants[i]
        a_dv, a_f1v, a_dw, a_f1w = p._at_t
        self.mp[:, i] = (
            p.x,
            p.y,
            p.theta,
            p._yaw_raw,
            p.v,
            p.omega,
            p.wheel_speed_r,
            p.wheel_speed_l,
            p.d_v,
            p.d_w,
            a_dv,
            a_f1v,
            a_dw,
            a_f1w,
            0.0,
            0.0,
            0.0,
        )

    def advance(self, k0: int, k1: int) -> None:
        """Control steps ``k0 .. k1 - 1`` of every live run (with noise: ``k1 - k0`` at most
        :attr:`noise_block`), then each live plant's warning counters."""
        if self.noisy:
            self._draw(k0, k1)
        obs, law, aw = self.codes
        sig, sines, n_sin, polys, n_poly = self.tables
        t0 = time.perf_counter()
        with self._threads():
            KML.run(
                k0,
                k1,
                self.steps,
                self.every,
                self.dt,
                self.traj,
                self.noisy,
                obs,
                law,
                aw,
                self.demand,
                self.c,
                self.s,
                self.ref,
                self.rtab,
                self.delay,
                self.ring,
                self.noise,
                self.rec_row,
                self.rec,
                self.mt,
                self.n_rec,
                self.ss,
                self.fin,
                self.m_nom,
                self.status,
                self.fail,
                self.fn,
                self.adr,
                self.mi,
                self.mq,
                self.mp,
                sig,
                sines,
                n_sin,
                polys,
                n_poly,
                self.ev_step,
                self.ev_payload,
                self.scratch,
            )
        self.kernel_s += time.perf_counter() - t0
        self.poll(k1)

    def poll(self, k1: int) -> None:
        """Each live plant's warning counters after steps up to ``k1 - 1``: a warning stops
        its run at the step the plant has reached."""
        k = min(k1, self.steps)  # the steps each live plant has taken
        for i in np.flatnonzero(self.status < 0).tolist():
            p = self.plants[i]
            p._k = k
            p.t = k * p.dt
            try:
                p.poll()
            except DivergedError as exc:
                self.status[i] = k
                self.warned[i] = (exc, (k1 - 1) // self.every)  # the last sample recorded

    def error(self, i: int) -> tuple[DivergedError, int]:
        """Failed run ``i``'s DivergedError (the single loop's) and its last recorded
        sample's index."""
        k = int(self.status[i])
        if i in self.warned:  # found after the call's last step
            return self.warned[i]
        p = self.plants[i]
        what = self.fail[0, i]
        if what == KML.FAIL_TORQUE:
            a, b = self.fail[1:3, i].tolist()
            cause = f"non-finite wheel torque ({a!r}, {b!r}) from the controller"
            return DivergedError(k * self.dt, k, cause), (k - 1) // self.every
        p._k = k
        p.t = k * p.dt
        if what == KMP.FAIL_INPUT:  # step k recorded, then refused before stepping
            return p.diverged(input_cause(*self.fail[1:3, i].tolist())), k // self.every
        vb, wb, qx, qy, z = self.fail[1:6, i].tolist()
        return p.diverged(p._envelope_cause(vb, wb, qx, qy, z)), (k - 1) // self.every

    def metrics(self, i: int) -> dict:
        """Run ``i``'s metrics (:func:`wmr.analysis.metrics.compute`'s names), with the slip."""
        return self._slip(super().metrics(i), i)

    def all_metrics(self) -> list[dict]:
        """Every run's :meth:`metrics` at once, finite values only."""
        return [self._slip(m, i) for i, m in enumerate(super().all_metrics())]

    def _slip(self, out: dict, i: int) -> dict:
        for name, row in (("rms_slip_v", KML.M_SLIP), ("rms_slip_w", KML.M_SLIP + 1)):
            value = float(np.sqrt(self.mt[row, i] / self.n_rec))
            if np.isfinite(value):
                out[name] = value
        return out

    #: The plant state's rows by name (:meth:`Runs.state`, :meth:`Runs.measure`).
    STATE = {
        "x": KMP.P_X,
        "y": KMP.P_Y,
        "theta": KMP.P_TH,
        "v": KMP.P_V,
        "omega": KMP.P_W,
        "wheel_speed_r": KMP.P_WR,
        "wheel_speed_l": KMP.P_WL,
        "ta_r": KMP.P_TA_R,
        "ta_l": KMP.P_TA_L,
        "d_v": KMP.P_DV,
        "d_w": KMP.P_DW,
    }

    def step(self, k: int, u_r, u_l) -> None:
        """Control step ``k`` of every live run with the inputs ``u_r, u_l`` (arrays of N), on
        ``nthread`` threads."""
        sig, sines, n_sin, polys, n_poly = self.tables
        with self._threads():
            KMP.step_all(
                k,
                self.dt,
                u_r,
                u_l,
                self.fn,
                self.adr,
                self.mi,
                self.mq,
                self.mp,
                sig,
                sines,
                n_sin,
                polys,
                n_poly,
                self.ev_step,
                self.ev_payload,
                self.scratch,
                self.status,
                self.fail,
            )

    @contextmanager
    def _threads(self):
        """numba's thread count set to :attr:`nthread` for a call, and put back after."""
        threads = numba.get_num_threads()
        if self.nthread is not None:
            numba.set_num_threads(min(self.nthread, numba.config.NUMBA_NUM_THREADS))
        try:
            yield
        finally:
            numba.set_num_threads(threads)

    def raw_signals(self):
        """Every run's raw readings now (:attr:`MujocoPlant.RAW_SIGNALS` rows)."""
        KMP.raw_into(self.raw, self.adr, self.mi)
        return self.raw
