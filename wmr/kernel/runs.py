"""N runs of one structure through a compiled loop: their arrays, the loop called over chunks
of steps, and what came out (per run its status, samples, metrics).

The single loop (:mod:`wmr.loop`, N = 1) and the batch (:mod:`wmr.batch.driver`) both drive
the runs through :class:`IdealRuns` on the ideal plant and
:class:`wmr.kernel.mujoco_runs.MujocoRuns` on MuJoCo: one implementation of the per-step
path."""

from __future__ import annotations

import numpy as np

from wmr.analysis.metrics import windows
from wmr.errors import DivergedError
from wmr.kernel import loop as KL
from wmr.kernel import metrics as KM
from wmr.kernel import pack
from wmr.kernel import plant as KP
from wmr.kernel import step as KS
from wmr.kernel.controller import N_S
from wmr.kernel.plant import N_P
from wmr.plants.base import envelope_cause
from wmr.plants.ideal import SPEED_ENVELOPE, YAW_RATE_ENVELOPE

#: Samples x runs of the pre-drawn noise of one call (per channel), as the batch drew it.
NOISE_ELEMENTS = 1 << 21
#: Control steps of noise drawn per call at most. The values do not depend on it: each run's
#: generator fills its block in sequence, as the single run draws its chunks.
NOISE_STEPS = 250


class Runs:
    """What the compiled loops share for the runs ``scenarios`` (one structure,
    :func:`wmr.kernel.pack.compiled`), their controllers believing ``nominal``: the
    controller's arrays, the references, the disturbance tables, the pre-drawn noise, the
    recorded samples of the runs ``keep`` (the kernel's signals, then ``extra`` rows), every
    run's online metrics (``n_metrics`` rows), the status.

    Attributes: ``status`` (per run -1 while alive, else the step it failed at), ``fail``
    (what failed, and ``n_fail - 1`` values), ``names`` (the recorded signals), ``rec``
    (``(kept runs, signals, samples)``). ``builtin=False``: the runs' controller is a
    :class:`wmr.api.BatchController` outside the kernel (:meth:`IdealRuns.measure` and
    ``step``): no built-in controller's arrays."""

    def __init__(
        self,
        scenarios,
        nominal,
        keep=(),
        noise_chunk: int | None = None,
        extra=(),
        n_metrics: int = KM.N_M,
        n_fail: int = 3,
        builtin: bool = True,
    ):
        sc0 = scenarios[0]
        n = self.n = len(scenarios)
        self.scenarios = scenarios
        self.dt = sc0.control_dt
        self.steps = sc0.steps
        self.every = sc0.record_every
        self.n_rec = self.steps // self.every + 1
        self.traj = sc0.mode == "trajectory"
        self.noisy = sc0.noise.active
        self.demand = sc0.controller.aware
        if builtin:  # the built-in controller's arrays (a batch controller has its own)
            self.codes = pack.structure_codes(sc0)
            self.c = pack.controller_params(scenarios, nominal)
        else:
            self.codes, self.c = None, np.zeros((0, n))
        self.ref, self.rtab = pack.references(scenarios)
        # an actuator delay of delay[i] steps: the last commands of each run, oldest first
        # at k % delay[i] (:mod:`wmr.kernel.loop`), zero before the first ones
        self.delay = np.array([sc.actuator.delay_steps(self.dt) for sc in scenarios], np.int64)
        self.ring = np.zeros((2, max(int(self.delay.max(initial=0)), 1), n))
        self.tables = pack.signal_tables(scenarios)
        self.m_nom = np.array([[r.m_v for r in nominal], [r.m_w for r in nominal]])
        self.s = np.zeros((N_S, n))
        self.mt = np.zeros((n_metrics, n))
        self.ss, self.fin = windows(self.n_rec)
        self.status = np.full(n, -1, dtype=np.int64)
        self.fail = np.zeros((n_fail, n))
        # the rows a measurement reads, once (not per step)
        self._rows = np.array([self.STATE[name] for name in KS.STATE_ROWS], dtype=np.int64)
        self.names = pack.signal_names(sc0) + tuple(extra)
        self.keep = tuple(keep)
        self.rec_row = np.full(n, -1, dtype=np.int64)
        self.rec_row[list(self.keep)] = np.arange(len(self.keep))
        self.rec = np.zeros((max(len(self.keep), 1), len(self.names), self.n_rec))
        if self.noisy:
            self.gens = [np.random.default_rng(sc.noise.seed) for sc in scenarios]
            self.std = [np.array([sc.noise.v, sc.noise.omega]) for sc in scenarios]
            kb = noise_chunk or max(1, min(NOISE_STEPS, NOISE_ELEMENTS // n))
            self.noise = np.empty((n, kb, 2))
        else:
            self.noise = np.zeros((1, 1, 2))

    #: The plant state's rows by name, :data:`wmr.kernel.step.STATE_ROWS` and ``d_v, d_w``
    #: among them (each plant's class names its own).
    STATE: dict = {}

    def measure(self, k: int, k0: int, m) -> None:
        """Control step ``k``'s measurement of every run into ``m`` (a
        :class:`wmr.api.BatchMeasurement`; the noise block drawn from step ``k0``), from the
        plant state :attr:`plant`."""
        m.t = k * self.dt
        m.step = k
        KS.measure_all(
            k,
            self.dt,
            self.traj,
            self.noisy,
            self.ref,
            self.rtab,
            self.noise,
            k0,
            self.plant,
            self._rows,
            m.rows,
        )

    def state(self, name: str) -> np.ndarray:
        """Every run's plant ``name`` (a key of :attr:`STATE`) now: a view of its row."""
        return self.plant[self.STATE[name]]

    def clear(self) -> None:
        """Every run alive again, its metrics, controller state, delayed commands and failure
        cleared (a reset)."""
        self.status.fill(-1)
        self.fail.fill(0.0)
        self.mt.fill(0.0)
        self.s.fill(0.0)
        self.ring.fill(0.0)

    @property
    def noise_block(self) -> int:
        """Control steps per call of the loop with pre-drawn noise (0: no noise)."""
        return self.noise.shape[1] if self.noisy else 0

    def _draw(self, k0: int, k1: int) -> None:
        """Each live run's noise of steps ``k0 .. k1 - 1`` from its own generator, drawn as its
        single run draws it (``standard_normal * std``, ``(v, omega)`` per step)."""
        m = k1 - k0
        for i, (g, std) in enumerate(zip(self.gens, self.std, strict=True)):
            if self.status[i] < 0:
                d = self.noise[i, :m]
                g.standard_normal(out=d)
                np.multiply(d, std, out=d)

    def chunks(self, size: int):
        """``(k0, k1)`` of the calls that step the runs to their end, ``size`` steps each (or
        the noise block)."""
        size = min(size, self.noise_block) if self.noisy else size
        for k0 in range(0, self.steps + 1, size):
            yield k0, min(self.steps + 1, k0 + size)

    def metrics(self, i: int) -> dict:
        """Run ``i``'s metrics (:func:`wmr.analysis.metrics.compute`'s names)."""
        return KM.result(
            self.mt, i, self.n_rec, self.ss, self.traj, self.demand, self.lo[i], self.hi[i]
        )

    def all_metrics(self) -> list[dict]:
        """Every run's :meth:`metrics` at once, its finite values only
        (:func:`wmr.kernel.metrics.results`)."""
        return KM.results(self.mt, self.n_rec, self.ss, self.traj, self.demand, self.lo, self.hi)

    def signals(self, i: int) -> dict:
        """Kept run ``i``'s recorded signals (views), by name, in recording order."""
        rows = self.rec[self.rec_row[i]]
        return {name: rows[k] for k, name in enumerate(self.names)}


class IdealRuns(Runs):
    """The runs ``scenarios`` (one structure, :func:`wmr.kernel.pack.compiled`) on ideal
    plants of the true ``robots``, their controllers believing ``nominal``; the samples of the
    runs ``keep`` are recorded, every run's metrics accumulated (:class:`Runs`; ``fail``:
    :data:`wmr.kernel.loop.FAIL_TORQUE` or ``FAIL_ENVELOPE`` and two values)."""

    def __init__(
        self,
        scenarios,
        robots,
        nominal,
        keep=(),
        noise_chunk: int | None = None,
        builtin: bool = True,
    ):
        super().__init__(scenarios, nominal, keep, noise_chunk, builtin=builtin)
        self.q = pack.plant_params(scenarios, robots)
        #: steps per block of the disturbance evaluated once per table row and step (0: per
        #: run; :func:`wmr.kernel.loop.table_block`)
        self.block = KL.table_block(self.n, len(self.tables[2]))
        self.ev_step, self.ev_inv = pack.events(scenarios, robots, self.dt)
        self.m_v = [r.m_v for r in robots]  # the true robots' [kg]: 1 / m_v at reset
        self.p = self.plant = np.zeros((N_P, self.n))
        self.lo = self.q[4]
        self.hi = self.q[5]

    def reset(self, poses, velocities, dead=None) -> None:
        """Every run at ``poses`` (3 x N) moving at ``velocities`` (2 x N); runs ``dead`` (a
        bool array) stopped at step 0."""
        sig, sines, n_sin, polys, n_poly = self.tables
        inv_mv = np.array([1.0 / m for m in self.m_v])
        self.clear()
        KL.reset(
            self.p,
            self.q,
            np.ascontiguousarray(poses, dtype=float),
            np.ascontiguousarray(velocities, dtype=float),
            sig,
            sines,
            n_sin,
            polys,
            n_poly,
            inv_mv,
            self.status,
        )
        if dead is not None:
            self.status[dead] = 0

    def advance(self, k0: int, k1: int) -> None:
        """Control steps ``k0 .. k1 - 1`` of every live run (with noise: ``k1 - k0`` at most
        :attr:`noise_block`)."""
        if self.noisy:
            self._draw(k0, k1)
        obs, law, aw = self.codes
        sig, sines, n_sin, polys, n_poly = self.tables
        KL.run(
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
            self.p,
            self.q,
            self.ref,
            self.rtab,
            self.delay,
            self.ring,
            sig,
            sines,
            n_sin,
            polys,
            n_poly,
            self.block,
            self.ev_step,
            self.ev_inv,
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
        )

    def error(self, i: int) -> tuple[DivergedError, int]:
        """Failed run ``i``'s DivergedError (the single loop's) and its last recorded
        sample's index."""
        k = int(self.status[i])
        what, a, b = self.fail[:, i].tolist()
        if what == KL.FAIL_TORQUE:
            cause = f"non-finite wheel torque ({a!r}, {b!r}) from the controller"
        else:
            cause = envelope_cause(a, b, SPEED_ENVELOPE, YAW_RATE_ENVELOPE)
        return DivergedError(k * self.dt, k, cause), (k - 1) // self.every

    #: The plant state's rows by name (:meth:`Runs.state`, :meth:`Runs.measure`).
    STATE = {
        "x": KP.P_X,
        "y": KP.P_Y,
        "theta": KP.P_TH,
        "v": KP.P_V,
        "omega": KP.P_W,
        "wheel_speed_r": KP.P_WR,
        "wheel_speed_l": KP.P_WL,
        "ta_r": KP.P_TA_R,
        "ta_l": KP.P_TA_L,
        "d_v": KP.P_DV,
        "d_w": KP.P_DW,
    }

    def step(self, k: int, u_r, u_l) -> None:
        """Control step ``k`` of every live run with the applied torques ``u_r, u_l``."""
        sig, sines, n_sin, polys, n_poly = self.tables
        KP.step_all(
            k,
            self.dt,
            u_r,
            u_l,
            self.p,
            self.q,
            sig,
            sines,
            n_sin,
            polys,
            n_poly,
            self.ev_step,
            self.ev_inv,
            self.status,
            self.fail,
        )
