"""A batch whose controller is a user's vectorized form (:class:`wmr.api.BatchController`,
built by the plug-in class's ``batch`` classmethod): the controller runs in Python on arrays
of N, once per control step for all runs, and the plant's half of each step is the compiled
loop's (:class:`wmr.kernel.runs.IdealRuns`, :class:`wmr.kernel.mujoco_runs.MujocoRuns` without
the built-in controller): every run's measurement, then every live run's step on numba's
threads. So the physics of N runs costs one crossing into Python per control step, not N.

Per control step, the single loop's protocol on arrays (:func:`wmr.loop.steps`): measure ->
``reset`` (step 0) and ``compute`` -> the channel map (``outputs = "channels"``) -> the finite
check (a run with a non-finite torque is stopped, and rerun alone after the batch for its
single run's error line) -> the torque source's clip -> record -> step -> ``applied``. Every
run's samples are recorded, and its trace is finished and scored as its single run's
(:func:`wmr.trace.finish.finalize`, :func:`wmr.trace.result.trace_metrics`); the runs go in
groups whose samples fit :data:`MEMORY`. A batch form that raises, returns the wrong shape,
or is refused by its class gives way to the per-run loop (each run then says what it says
alone).
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np

from wmr.api import BatchMeasurement
from wmr.batch.record import run_meta
from wmr.batch.robots import ideal_robots, mujoco_plants
from wmr.control.plugin_values import FAULTS
from wmr.trace import LOOP_SIGNALS, NOISE_SIGNALS, TRAJECTORY_SIGNALS, Trace

#: Bytes of recorded samples per group of runs (every run's trace is recorded, for its metrics).
MEMORY = 256 << 20
#: Control steps between MuJoCo's warning polls and progress reports (the single loop's).
POLL = 250

_NO_DERIVED = SimpleNamespace(finalize=lambda arrays, n: None)  # the ideal plant derives none


def batch_form(scenarios):
    """The batch form of the runs' controller (``controller.kind``'s class, its ``batch``
    classmethod with each run's params), or None: no such form, or one that fails to build
    (then the per-run loop reports each run's own error)."""
    from wmr.control.paper_controller import CONTROLLERS
    from wmr.control.plugins import thaw

    sc0 = scenarios[0]
    try:
        cls = CONTROLLERS.factory(sc0.controller.kind, sc0.plugin_path)
        make = getattr(cls, "batch", None)
        form = None if make is None else make([thaw(sc.controller.params) for sc in scenarios])
    except FAULTS:
        return None
    if form is None or sc0.mode not in getattr(form, "modes", ()):
        return None
    # what the single runs declare, the batch form must: outputs and recorded signals
    for attr, default in (("outputs", "wheels"), ("signals", ())):
        if tuple(np.atleast_1d(getattr(form, attr, default))) != tuple(
            np.atleast_1d(getattr(cls, attr, default))
        ):
            return None
    return form


def group_size(scenarios, plant: str, n_signals: int) -> int:
    """Runs per group: as many as :data:`MEMORY` holds of their recorded samples."""
    sc0 = scenarios[0]
    per_run = 8 * (n_signals + 10 * (plant == "mujoco")) * (sc0.steps // sc0.record_every + 1)
    return max(1, MEMORY // max(per_run, 1))


def run(scenarios, plant: str, keep, nthread, report):
    """The runs through their batch form, in groups; None if the form gave way (the caller
    runs them per run). Returns ``(status, error, metrics, traces)`` lists and dict."""
    form = batch_form(scenarios)
    if form is None:
        return None
    size = group_size(scenarios, plant, 32 + len(getattr(form, "signals", ())))
    status, error, metrics, traces = [], [], [], {}
    done, total = 0, sum(sc.steps for sc in scenarios)
    for g0 in range(0, len(scenarios), size):
        group = scenarios[g0 : g0 + size]
        if g0 > 0:
            form = batch_form(group)
            if form is None:
                return None
        out = _group(group, plant, form, nthread)
        if out is None:
            return None
        for i, (s, e, mt, tr) in enumerate(out):
            status.append(s)
            error.append(e)
            metrics.append(mt)
            if tr is not None and g0 + i in keep:
                traces[g0 + i] = tr
        done += sum(sc.steps for sc in group)
        if report is not None:
            report(done, total)
    return status, error, metrics, traces


def _torques(out, n: int):
    """A batch form's ``compute`` result as two float arrays of N, or None."""
    try:
        tau_r, tau_l = out
        tau_r = np.asarray(tau_r, dtype=float)
        tau_l = np.asarray(tau_l, dtype=float)
    except (TypeError, ValueError):
        return None
    if tau_r.shape != (n,) or tau_l.shape != (n,):
        return None
    return tau_r, tau_l


def _plants(scenarios, plant: str, nthread):
    """The compiled plants' half of the runs (no built-in controller), their true and nominal
    robots, and each run's object :func:`wmr.trace.finish.finalize` derives its signals with."""
    from wmr.loop import initial_pose

    poses = np.array([initial_pose(sc) for sc in scenarios], dtype=float).T
    vel = np.array([[sc.initial.v for sc in scenarios], [sc.initial.omega for sc in scenarios]])
    if plant == "ideal":
        from wmr.batch.ideal import refused_payloads
        from wmr.kernel.runs import IdealRuns

        robots = ideal_robots(scenarios)
        nominal = [sc.nominal.of(r) for sc, r in zip(scenarios, robots, strict=True)]
        runs = IdealRuns(scenarios, robots, nominal, noise_chunk=POLL, builtin=False)
        runs.reset(poses, vel, refused_payloads(scenarios, [r.m_v for r in robots]))
        return runs, robots, nominal, [_NO_DERIVED] * len(scenarios)
    from wmr.kernel.mujoco_runs import MujocoRuns

    plants, refused = mujoco_plants(scenarios)
    robots = [p.robot for p in plants]
    nominal = [sc.nominal.of(r) for sc, r in zip(scenarios, robots, strict=True)]
    runs = MujocoRuns(scenarios, plants, nominal, noise_chunk=POLL, nthread=nthread, builtin=False)
    runs.reset(poses, vel)
    runs.status[refused] = 0
    return runs, robots, nominal, plants


def _group(scenarios, plant: str, form, nthread):
    """One group's runs through ``form``: per run ``(status, error, metrics, trace)``, or
    None if the form raised or returned something else than two arrays of N."""
    from wmr.batch.fallback import run_one
    from wmr.trace.finish import finalize
    from wmr.trace.result import trace_metrics

    sc0 = scenarios[0]
    n = len(scenarios)
    steps, every, dt = sc0.steps, sc0.record_every, sc0.control_dt
    n_rec = steps // every + 1
    traj, noisy = sc0.mode == "trajectory", sc0.noise.active
    runs, robots, nominal, finishers = _plants(scenarios, plant, nthread)
    mujoco = plant == "mujoco"
    ctrl_signals = tuple(getattr(form, "signals", ()))
    names = (
        LOOP_SIGNALS
        + (TRAJECTORY_SIGNALS if traj else ())
        + (NOISE_SIGNALS if noisy else ())
        + ctrl_signals
        + (runs.plants[0].RAW_SIGNALS if mujoco else ())
    )
    if len(set(names)) != len(names):
        return None  # a signal the loop records already: the single runs say which
    rec = np.zeros((n, len(names), n_rec))
    col = {name: k for k, name in enumerate(names)}
    m = BatchMeasurement(
        n, dt=dt, robots=nominal, mode=sc0.mode, torque_lo=runs.lo, torque_hi=runs.hi
    )
    channels = getattr(form, "outputs", "wheels") == "channels"
    half_r, big_r = 0.5 * m.robot.r, m.robot.R
    state = {name: runs.state(name) for name in ("x", "y", "theta", "v", "omega", "d_v", "d_w")}
    sources = [(col[k], state[k]) for k in ("x", "y", "theta", "v", "omega", "d_v", "d_w")]
    if traj:
        sources += [(col[k], getattr(m, k)) for k in TRAJECTORY_SIGNALS]
    if noisy:
        sources += [(col["v_meas"], m.v), (col["omega_meas"], m.omega)]
    applied = getattr(form, "applied", None)
    u_r, u_l = np.zeros(n), np.zeros(n)  # the inputs of a step, written in place
    try:
        if ctrl_signals:
            form.bind({name: rec[:, col[name]] for name in ctrl_signals})
        k0 = 0
        for k in range(steps + 1):
            if noisy and k % runs.noise_block == 0:
                k0 = k
                runs._draw(k, min(steps + 1, k + runs.noise_block))
            runs.measure(k, k0, m)
            if k % every == 0:  # the measurement as the loop measured it, before compute
                j = k // every
                rec[:, col["t"], j] = m.t
                for c, src in sources:
                    rec[:, c, j] = src
            if k == 0:
                form.reset(m)
            tau = _torques(form.compute(m), n)
            if tau is None:
                return None
            tau_r, tau_l = tau
            if channels:  # (tau_v, tau_w) -> wheels: wmr.dynamics.channel_to_wheel
                tau_r, tau_l = (
                    half_r * (tau_r + tau_l / big_r),
                    half_r * (tau_r - tau_l / big_r),
                )
            # finite? (NaN or inf times 0 is NaN): the check and the clip into the step's arrays
            with np.errstate(invalid="ignore"):
                np.multiply(tau_r, 0.0, out=u_r)
                np.add(u_r, tau_l, out=u_l)
                np.multiply(u_l, 0.0, out=u_l)
            if np.isnan(u_l).any():
                bad = np.isnan(u_l) & (runs.status < 0)
                runs.status[bad] = k  # stopped; rerun alone for the single run's line
            np.clip(tau_r, runs.lo, runs.hi, out=u_r)
            np.clip(tau_l, runs.lo, runs.hi, out=u_l)
            if k % every == 0:
                rec[:, col["tau_r"], j] = tau_r
                rec[:, col["tau_l"], j] = tau_l
                if ctrl_signals:
                    form.record(j)
                if mujoco:
                    rec[:, len(names) - 6 :, j] = runs.raw_signals().T
            if k == steps:
                break
            runs.step(k, u_r, u_l)
            if applied is not None:
                if channels:  # wmr.dynamics.wheel_to_channel
                    applied((u_r + u_l) / m.robot.r, (u_r - u_l) * big_r / m.robot.r)
                else:
                    applied(u_r, u_l)
            if mujoco and (k + 1) % POLL == 0:
                runs.poll(k + 1)
        if mujoco:
            runs.poll(steps + 1)
        metas = [form.metadata(i) for i in range(n)]
        json.dumps(metas, allow_nan=False)  # into trace.npz as JSON, as a single run's
    except (*FAULTS, TypeError, ValueError):
        return None
    out = []
    for i, sc in enumerate(scenarios):
        if runs.status[i] >= 0:  # rerun alone: the single run's DivergedError and partial trace
            out.append(run_one(sc, plant, True))
            continue
        arrays = {name: rec[i, k] for k, name in enumerate(names)}
        for name in getattr(finishers[i], "DERIVED_SIGNALS", ()):
            arrays[name] = np.zeros(n_rec)
        lo, hi = float(runs.lo[i]), float(runs.hi[i])
        finalize(finishers[i], arrays, n_rec, nominal[i], (lo, hi), sc)
        plant_meta = {"plant": "ideal"} if not mujoco else runs.plants[i].metadata()
        tr = Trace(arrays, run_meta(sc, robots[i], metas[i], plant_meta))
        out.append(("completed", None, trace_metrics(tr), tr))
    return out
