"""The batched closed loop: N runs of one structure stepped together over time.

Per control step k, for all runs at once (the protocol of :mod:`wmr.loop`, on arrays of N):
measure (the plant's state, seeded noise per run, the references and pose errors) ->
``compute`` (:class:`wmr.batch.control.PaperBatch`, or :class:`wmr.batch.aware.AwareBatch`
for the saturation-aware variants) -> finite check -> actuate (each run's
torque limit) -> record (:class:`wmr.batch.record.Recorder`) -> advance the plant
(:class:`~wmr.batch.mujoco_batch.MujocoBatch`) -> envelope. On the ideal plant the whole loop
is the compiled one (:class:`wmr.kernel.runs.IdealRuns`, docs/compiled-loop.md).

A run that diverges (a non-finite torque, a state outside the plant's envelope, a MuJoCo
warning or error) is taken out of the batch at that step, the others go on; after the batch it
is rerun alone (:func:`wmr.batch.fallback.run_one`), which gives its DivergedError line, its
finite partial trace and that trace's metrics exactly as a single run does. A batch whose
controller, observer or law has no vectorized form (a plug-in) runs each run through the
single-run loop instead (``engine = "per-run"``), and so does a batch on actuators other than
the torque source (a DC motor's runs, with or without an ``anti_windup`` variant).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from wmr import _validate as V
from wmr.batch.aware import make_batch_controller
from wmr.batch.fallback import run_one
from wmr.batch.measure import (
    BatchMeasurement,
    CircleReferences,
    Scratch,
    VelocityReferences,
    pose_error_into,
)
from wmr.batch.record import OnlineMetrics, Recorder, assemble
from wmr.batch.result import BatchResult, finite_metrics, trace_metrics
from wmr.batch.spec import PLANTS, compatible, kept
from wmr.errors import ConfigError
from wmr.kernel.pack import compiled
from wmr.scenario import Scenario
from wmr.trace import LOOP_SIGNALS, NOISE_SIGNALS, TRAJECTORY_SIGNALS

_CHUNK = 2000  # control steps between progress reports and plant polls (as wmr.loop)
NOISE_ELEMENTS = 1 << 21  # samples x runs of one block of pre-drawn noise (per channel)


def _progress(progress, total: int):
    """``progress``: None (a tqdm bar on a terminal for big batches), False, True, or a
    callable ``f(done, total)`` [run-steps] -> a callable or None."""
    if callable(progress) and not isinstance(progress, bool):
        return progress, None
    if progress is None:
        progress = sys.stderr.isatty() and total >= 1_000_000
    if not progress:
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=total, desc="batch", unit="step", unit_scale=True, leave=False)
    return (lambda done, _total: bar.update(done - bar.n)), bar


def run(
    scenarios: Sequence[Scenario],
    plant: str = "ideal",
    *,
    keep_traces="none",
    nthread: int | None = None,
    progress=None,
) -> BatchResult:
    """Run ``scenarios`` (one structure: :func:`wmr.batch.compatible`) on ``plant``
    (``"ideal"`` or ``"mujoco"``) together; each run equals its single run
    (:func:`wmr.loop.run`).

    ``keep_traces``: ``"none"`` (metrics only), ``"all"``, an int k (the first k runs) or run
    indices. ``nthread``: MuJoCo's batch threads (None: every core). ``progress``: a callable
    ``f(done, total)`` in run-steps, True/False for a tqdm bar, None (a bar on a terminal for
    a big batch). A diverged or failed run is a result, never the end of the batch.
    """
    t0 = time.perf_counter()
    scenarios = tuple(scenarios)
    V.choice("plant", plant, PLANTS)
    compatible(scenarios, plant)
    keep = kept(keep_traces, len(scenarios))
    if nthread is not None and (
        isinstance(nthread, bool) or not isinstance(nthread, int) or nthread < 1
    ):
        raise ConfigError(f"nthread: expected an integer >= 1 or None, got {nthread!r}")
    if not scenarios:
        return BatchResult((), [], [], [], {}, plant, "vectorized", 0.0)
    report, bar = _progress(progress, sum(sc.steps for sc in scenarios))
    try:
        # the vectorized forms: the paper's controller (eq. 22, or its aware variants) on
        # torque motors
        # (sensors, an actuator delay and references other than the circle exist only in
        # the single loop: per run)
        sc0 = scenarios[0]
        simple = (
            not sc0.sensors.active
            and not sc0.actuator.delay
            and (sc0.mode == "velocity" or not sc0.reference.varying)
        )
        if plant == "ideal" and simple and compiled(sc0):  # the compiled loop (wmr.kernel)
            result = _compiled_ideal(scenarios, keep, report)
        elif plant == "mujoco" and simple and compiled(sc0) and _mujoco_available():
            result = _compiled_mujoco(scenarios, keep, nthread, report)
        else:
            result = _per_run(scenarios, plant, keep, report)
    finally:
        if bar is not None:
            bar.close()
    result.wall_s = time.perf_counter() - t0
    return result


def _per_run(scenarios, plant, keep, report) -> BatchResult:
    status, error, metrics, traces = [], [], [], {}
    done, total = 0, sum(sc.steps for sc in scenarios)
    for i, sc in enumerate(scenarios):
        s, e, m, tr = run_one(sc, plant, i in keep)
        status.append(s)
        error.append(e)
        metrics.append(m)
        if tr is not None:
            traces[i] = tr
        done += sc.steps
        if report is not None:
            report(done, total)
    return BatchResult(scenarios, status, error, metrics, traces, plant, "per-run")


def _make_plant(scenarios, plant, nthread):
    from wmr.batch.mujoco_batch import MujocoBatch

    return MujocoBatch(scenarios, nthread=nthread)


def _meta(sc: Scenario, robot, ctrl_meta: dict, plant_meta: dict) -> dict:
    """Run metadata, as :func:`wmr.loop.run` stores it."""
    from wmr.trace.finish import run_metadata

    return run_metadata(sc, robot, sc.actuator.build(), sc.steps, ctrl_meta, plant_meta)


def _compiled_ideal(scenarios, keep, report) -> BatchResult:
    """The runs on the ideal plant through the compiled loop (:class:`wmr.kernel.runs.
    IdealRuns`): stepped a chunk of :data:`_CHUNK` steps at a time (progress in between), the
    diverged runs then rerun alone."""
    from wmr.batch.ideal import refused_payloads
    from wmr.kernel.runs import IdealRuns
    from wmr.loop import initial_pose

    plant = _make_plant_robots(scenarios)
    nominal = [sc.nominal.of(r) for sc, r in zip(scenarios, plant, strict=True)]
    runs = IdealRuns(scenarios, plant, nominal, keep)
    poses = np.array([initial_pose(sc) for sc in scenarios], dtype=float).T
    vel = np.array([[sc.initial.v for sc in scenarios], [sc.initial.omega for sc in scenarios]])
    runs.reset(poses, vel, refused_payloads(scenarios, [r.m_v for r in plant]))
    _step_chunks(runs, report)
    return _results(scenarios, runs, "ideal", keep, plant, nominal, lambda i: {"plant": "ideal"})


def _mujoco_available() -> bool:
    from wmr.kernel.mujoco_runs import available

    return available()


def _compiled_mujoco(scenarios, keep, nthread, report) -> BatchResult:
    """The runs on MuJoCo through the compiled loop (:class:`wmr.kernel.mujoco_runs.
    MujocoRuns`): each run its own plant, built from its robot's model
    (:func:`_mujoco_plants`), the runs on ``nthread`` of numba's threads, the diverged runs
    then rerun alone."""
    from wmr.kernel.mujoco_runs import MujocoRuns
    from wmr.loop import initial_pose

    plants, refused = _mujoco_plants(scenarios)
    robots = [p.robot for p in plants]
    nominal = [sc.nominal.of(r) for sc, r in zip(scenarios, robots, strict=True)]
    runs = MujocoRuns(scenarios, plants, nominal, keep, nthread=nthread)
    poses = np.array([initial_pose(sc) for sc in scenarios], dtype=float).T
    vel = np.array([[sc.initial.v for sc in scenarios], [sc.initial.omega for sc in scenarios]])
    runs.reset(poses, vel)
    runs.status[refused] = 0
    _step_chunks(runs, report)
    enc = {i: (p._half_r, p._r_over_2R) for i, p in enumerate(plants)}
    return _results(
        scenarios, runs, "mujoco", keep, robots, nominal, lambda i: plants[i].metadata(), enc
    )


def _mujoco_plants(scenarios):
    """Each run's :class:`~wmr.plants.mujoco.MujocoPlant` on a copy of its robot's model (the
    scene of the first run without its drawn path, which never collides; a robot differing
    from the first only in patched fields patched: :class:`wmr.batch.robots.RobotModels`),
    and the runs whose payload events their plant refuses (those get a plant without them and
    are rerun alone, for the single run's error)."""
    import copy

    from wmr.batch.robots import RobotModels
    from wmr.errors import ConfigError
    from wmr.plants.mujoco import MujocoPlant
    from wmr.plants.scene import arena_for, scene_for

    sc0 = scenarios[0]
    arena = replace(arena_for(sc0), path=None)
    models = RobotModels(lambda spec: scene_for(replace(sc0, robot=spec), arena=arena), sc0.robot)
    templates: dict = {}
    plants, refused = [], []
    for i, sc in enumerate(scenarios):
        v = models.variant(sc.robot)
        template = templates.get(id(v))
        if template is None:
            template = copy.copy(v.model if v.model is not None else models.base)
            for field, values in v.fields.items():
                target = template.opt if field.startswith("opt.") else template
                name = field[4:] if field.startswith("opt.") else field
                if isinstance(getattr(target, name), np.ndarray):
                    getattr(target, name)[...] = values
                else:
                    setattr(target, name, values.item())
            templates[id(v)] = template
        args = (copy.copy(template), sc.control_dt, sc.disturbances)
        opts = dict(velocity_source=sc.mujoco.velocity_source, actuator=sc.actuator)
        try:
            plants.append(MujocoPlant(*args, events=sc.events, **opts))
        except ConfigError:  # its payload events: the single run says so
            plants.append(MujocoPlant(*args, **opts))
            refused.append(i)
    return plants, np.array(refused, dtype=np.int64)


def _step_chunks(runs, report) -> None:
    """Step ``runs`` to their end, :data:`_CHUNK` steps at a time (progress in between)."""
    n, steps = runs.n, runs.steps
    sub = runs.noise_block or _CHUNK
    for chunk in range(0, steps + 1, _CHUNK):
        for k0 in range(chunk, min(steps + 1, chunk + _CHUNK), sub):
            runs.advance(k0, min(steps + 1, chunk + _CHUNK, k0 + sub))
        if (runs.status >= 0).all():
            break
        if report is not None:
            report(n * min(steps, chunk + _CHUNK), n * steps)


def _results(scenarios, runs, plant, keep, robots, nominal, plant_meta, encoders=None):
    """The batch's result from the compiled ``runs``: the failed runs rerun alone (their
    single run's DivergedError line, partial trace and its metrics), the kept runs' traces."""
    from wmr.kernel.pack import controller_metadata

    status, error, metric_list, traces = [], [], [], {}
    lean = runs.all_metrics()  # every run's, at once (the kept and the failed runs': below)
    for i, sc in enumerate(scenarios):
        if runs.status[i] >= 0:  # rerun alone: the single run's DivergedError and partial trace
            s, e, mt, tr = run_one(sc, plant, i in keep)
        else:
            s, e, tr = "completed", None, None
            if i in keep:
                meta = _meta(sc, robots[i], controller_metadata(sc), plant_meta(i))
                enc = None if encoders is None else encoders[i]
                tr = assemble(runs.signals(i), nominal[i], meta, enc)
                mt = trace_metrics(tr)
            else:
                mt = lean[i]
        status.append(s)
        error.append(e)
        metric_list.append(mt)
        if tr is not None:
            traces[i] = tr
    return BatchResult(scenarios, status, error, metric_list, traces, plant, "vectorized")


def _make_plant_robots(scenarios):
    """The runs' ideal plants' robots: each run's nominal robot of its compiled MJCF
    (:func:`wmr.plants.nominal_robot`), a robot differing only in patched fields patched."""
    from wmr.batch.robots import RobotModels
    from wmr.model import compile_scene
    from wmr.plants import nominal_robot

    spec0 = scenarios[0].robot
    models = RobotModels(compile_scene, spec0, base_robot=nominal_robot(spec0))
    return [models.variant(sc.robot).robot for sc in scenarios]


class _Noise:
    """Each run's measurement noise: its own generator (seeded as its single run's), drawn
    in blocks of steps, ``(v, omega)`` per step, exactly the single run's sequence."""

    def __init__(self, scenarios):
        from wmr.loop import _CHUNK as single_chunk

        n = len(scenarios)
        self.gens = [np.random.default_rng(sc.noise.seed) for sc in scenarios]
        self.std = [np.array([sc.noise.v, sc.noise.omega]) for sc in scenarios]
        self.block = max(1, min(single_chunk, NOISE_ELEMENTS // n))
        self.buf = np.empty((self.block, 2, n))
        self.rows = [(self.buf[i, 0], self.buf[i, 1]) for i in range(self.block)]
        self._draw = np.empty((self.block, 2))
        self.k0 = None

    def at(self, k: int):
        """``(noise_v, noise_omega)``, arrays of N, of step ``k`` (steps come in order)."""
        if self.k0 is None or k >= self.k0 + self.block:
            self.k0 = k
            d = self._draw
            for i, (g, std) in enumerate(zip(self.gens, self.std, strict=True)):
                g.standard_normal(out=d)
                np.multiply(d, std, out=d)  # (z * std), as the single run scales it
                self.buf[:, :, i] = d
        return self.rows[k - self.k0]


def _vectorized(scenarios, plant_kind, keep, nthread, report) -> BatchResult:
    sc0 = scenarios[0]
    n = len(scenarios)
    steps, every, dt = sc0.steps, sc0.record_every, sc0.control_dt
    n_rec = steps // every + 1
    traj = sc0.mode == "trajectory"
    noisy = sc0.noise.active
    plant = _make_plant(scenarios, plant_kind, nthread)
    try:
        true_robots = plant.robots
        # what each run's controller believes the robot to be ([nominal]; the robot itself
        # unless set), as the single loop gives its controller
        robots = [sc.nominal.of(r) for sc, r in zip(scenarios, true_robots, strict=True)]
        m = BatchMeasurement(n, dt=dt, robots=robots, mode=sc0.mode)
        refs = (CircleReferences if traj else VelocityReferences)(scenarios, m)
        # on MuJoCo, bit for bit: the C library's arctan (few runs, each costly)
        ctrl = make_batch_controller(scenarios, robots, m, exact=plant_kind == "mujoco")
        from wmr.loop import initial_pose

        poses = np.array([initial_pose(sc) for sc in scenarios], dtype=float).T
        plant.reset(
            poses,
            np.array([sc.initial.v for sc in scenarios], dtype=float),
            np.array([sc.initial.omega for sc in scenarios], dtype=float),
        )
        # the measurement reads the plant's arrays (updated in place); noise adds to copies
        for name in ("x", "y", "theta", "wheel_speed_r", "wheel_speed_l"):
            setattr(m, name, getattr(plant, name))
        noise = _Noise(scenarios) if noisy else None
        start_bad = getattr(plant, "bad", None)  # outside the envelope from the start
        if not noisy:
            m.v, m.omega = plant.v, plant.omega
        u_r, u_l = np.zeros(n), np.zeros(n)
        m.tau_r_applied, m.tau_l_applied = u_r, u_l
        sources = {
            "t": None,
            "x": plant.x,
            "y": plant.y,
            "theta": plant.theta,
            "v": plant.v,
            "omega": plant.omega,
            "tau_r": ctrl.tau_r,
            "tau_l": ctrl.tau_l,
            "tau_r_applied": u_r,
            "tau_l_applied": u_l,
            "d_v": plant.d_v,
            "d_w": plant.d_w,
        }
        assert tuple(sources) == LOOP_SIGNALS
        if traj:
            sources.update((k, getattr(m, k)) for k in TRAJECTORY_SIGNALS)
        if noisy:
            sources.update(zip(NOISE_SIGNALS, (m.v, m.omega), strict=True))
        sources.update(ctrl.arrays)
        sources.update(plant.extra_arrays())
        mujoco = plant_kind == "mujoco"
        encoders = plant.encoders if mujoco else None
        metrics = OnlineMetrics(
            sources,
            n_rec,
            [r.m_v for r in robots],
            [r.m_w for r in robots],
            plant.lo,
            plant.hi,
            traj,
            encoders,
        )
        rec = Recorder(sources, n_rec, keep) if keep else None
        dead = _loop(
            scenarios, plant, m, refs, ctrl, metrics, rec, noise, u_r, u_l, report, start_bad
        )
        if rec is not None:
            rec.flush()
        status, error, metric_list, traces = [], [], [], {}
        for i, sc in enumerate(scenarios):
            if dead[i]:  # rerun alone: the single run's DivergedError and partial trace
                s, e, mt, tr = run_one(sc, plant_kind, i in keep)
            else:
                s, e, tr = "completed", None, None
                if i in keep:
                    meta = _meta(sc, true_robots[i], ctrl.metadata(i), plant.metadata(i))
                    enc = None if encoders is None else (encoders[0][i], encoders[1][i])
                    tr = assemble(rec.trace_signals(i), robots[i], meta, enc)
                    mt = trace_metrics(tr)
                else:
                    mt = finite_metrics(metrics.result(i))
            status.append(s)
            error.append(e)
            metric_list.append(mt)
            if tr is not None:
                traces[i] = tr
    finally:
        plant.close()
    return BatchResult(scenarios, status, error, metric_list, traces, plant_kind, "vectorized")


def _loop(
    scenarios, plant, m, refs, ctrl, metrics, rec, noise, u_r, u_l, report, start_bad=None
) -> np.ndarray:
    """Step every run to the end; return the runs taken out as diverged (a bool array)."""
    sc0 = scenarios[0]
    n = len(scenarios)
    steps, every, dt = sc0.steps, sc0.record_every, sc0.control_dt
    traj = sc0.mode == "trajectory"
    lo, hi = plant.lo, plant.hi
    scratch = Scratch(n)
    z, z2 = np.empty(n), np.empty(n)
    dead = np.zeros(n, dtype=bool)
    any_dead = False if start_bad is None else _take_out(plant, dead, start_bad)
    plant_v, plant_w = plant.v, plant.omega
    for chunk in range(0, steps + 1, _CHUNK):
        with np.errstate(all="ignore"):  # runs gone bad carry inf/NaN until taken out
            for k in range(chunk, min(steps + 1, chunk + _CHUNK)):
                t = k * dt
                m.t = t
                m.step = k
                if noise is not None:
                    nv, nw = noise.at(k)
                    np.add(plant_v, nv, out=m.v)
                    np.add(plant_w, nw, out=m.omega)
                refs.at(t, m)
                if traj:
                    pose_error_into(m, scratch)
                if k == 0:
                    ctrl.reset(m)
                tau_r, tau_l = ctrl.compute(m)
                # finite torques? (NaN or inf times 0 is NaN, and NaN is truthy)
                np.multiply(tau_r, 0.0, out=z)
                np.multiply(tau_l, 0.0, out=z2)
                np.add(z, z2, out=z)
                if any_dead:
                    np.copyto(z, 0.0, where=dead)
                if z.any():
                    any_dead = _take_out(plant, dead, ~np.isfinite(z))
                np.clip(tau_r, lo, hi, out=u_r)
                np.clip(tau_l, lo, hi, out=u_l)
                if k % every == 0:
                    metrics.add(k // every)
                    if rec is not None:
                        rec.record(t)
                if k == steps:
                    break
                plant.step(u_r, u_l)
                if plant.bad is not None:
                    any_dead = _take_out(plant, dead, plant.bad)
                if any_dead and dead.all():
                    return dead
        bad = plant.poll()
        if bad is not None:
            any_dead = _take_out(plant, dead, bad)
        if report is not None:
            report(n * min(steps, chunk + _CHUNK), n * steps)
    return dead


def _take_out(plant, dead: np.ndarray, bad: np.ndarray) -> bool:
    """Mark the runs ``bad`` (a bool array) diverged, stop the plant stepping them."""
    new = bad & ~dead
    if new.any():
        dead |= new
        plant.deactivate(np.flatnonzero(new))
    return bool(dead.any())
