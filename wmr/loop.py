"""The closed loop: the only place that steps time.

``run(scenario, plant, controller=None)`` drives any :class:`~wmr.plants.base.Plant` with a
:class:`wmr.api.Controller` (default: the scenario's,
:func:`wmr.control.paper_controller.make_controller`) at a fixed control rate and returns a
:class:`~wmr.trace.Trace`. Per control step k (t_k = k dt), the protocol of :mod:`wmr.api`:

1. **measure**: the plant's v, omega (plus seeded measurement noise if asked), pose and wheel
   speeds, and the reference (velocity mode: ``v_d, omega_d`` and their rates; trajectory mode:
   the reference robot of eq. 31 and the pose error of eq. 32), into the run's
   :class:`~wmr.api.Measurement`;
2. **compute**: ``tau_r, tau_l = controller.compute(measurement)`` (``reset`` first, at k = 0;
   a controller with ``outputs = "channels"`` returns ``(tau_v, tau_w)``, mapped to the wheels
   by :func:`wmr.dynamics.channel_to_wheel` with the nominal ``r``, ``R``);
3. **actuate and record**: the actuator (:mod:`wmr.actuators`, the same model on every plant)
   turns the command into its input and the applied torque; the sample is recorded;
4. **advance** the plant one control step with the actuator input held;
5. **applied**: ``controller.applied(tau_r_applied, tau_l_applied)`` (channel forces for a
   controller of ``outputs = "channels"``).

Before step 0 the controller's declared ``modes`` must hold the scenario's mode (a one-line
ConfigError otherwise: :func:`wmr.control.checks.check_modes`).

:func:`steps` is that loop as a generator (it yields each measurement and is sent the
torques), so the same core serves :func:`run` and the environments of :mod:`wmr.envs`.

The trace holds the plant's state (``v``, ``omega`` are the plant's; ``v_meas``,
``omega_meas`` what the controller saw, with noise), the commanded and applied torques, the
injected disturbance ``d_v, d_w`` (for scoring only: the controller never sees it), the
controller's own signals, and the plant's. A controller that records its velocity command's
rate (``v_ref_rate``, ``omega_ref_rate``: the paper's does) also gets the lumped disturbance of
its velocity loop, ``delta = d + m v_d'`` (``delta_v``, ``delta_w``); what the nominal model
does not explain beyond it (payload inertia, slope gravity, contact effects on MuJoCo) is
measured after the run by :func:`wmr.analysis.responses.effective_disturbance`.

A run ends completed (the trace), diverged (:class:`~wmr.errors.DivergedError` carrying the
finite partial trace up to the last good step: a non-finite torque, or a plant state outside
its envelope), or with a :class:`~wmr.errors.PluginError` when a plug-in controller raises
(``sys.exit()`` too: :data:`wmr.control.plugins.FAULTS`) or returns something that is not two finite
numbers (no such torque ever reaches the plant).

The per-step path uses scalar float math and writes into preallocated arrays.
"""

from __future__ import annotations

import sys

import numpy as np

from wmr.api import Controller, Measurement
from wmr.control.checks import (
    channels_out,
    check_modes,
    checked_torques,
    controller_error,
    is_builtin,
    signals_of,
)
from wmr.control.checks import label as label_of
from wmr.control.plugins import FAULTS
from wmr.dynamics import pose_error, pose_from_error
from wmr.errors import ConfigError, DivergedError, PluginError
from wmr.plants.base import Plant
from wmr.scenario import Scenario
from wmr.scenario.sensors import POSE_SIGNALS
from wmr.trace import LOOP_SIGNALS, NOISE_SIGNALS, TRAJECTORY_SIGNALS, Trace
from wmr.trace.finish import REFERENCE_SIGNALS, derived_clip, finalize, metadata, partial

__all__ = ["REFERENCE_SIGNALS", "controller_error", "initial_pose", "run", "steps"]

_CHUNK = 250  # control steps between progress-bar updates and plant polls (MuJoCo warnings)


def initial_pose(scenario: Scenario) -> tuple[float, float, float]:
    """The robot's starting pose: ``initial.pose``, or in trajectory mode the pose whose error
    against the reference's start pose is ``initial.pose_error``."""
    if scenario.mode == "trajectory":
        return pose_from_error(*scenario.reference.pose(0.0), *scenario.initial.pose_error)
    return scenario.initial.pose


def _progress(total: int, enabled: bool | None, desc: str):
    if enabled is None:
        enabled = sys.stderr.isatty() and total >= 50_000
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", unit_scale=True, leave=False)


def run(
    scenario: Scenario,
    plant: Plant | str = "ideal",
    controller=None,
    *,
    progress: bool | None = None,
    compiled: bool = True,
    **plant_options,
) -> Trace:
    """Run ``scenario`` in closed loop on ``plant`` (a Plant, or ``"ideal"`` / ``"mujoco"``)
    with ``controller`` (a :class:`wmr.api.Controller`; None: the scenario's own).

    The plant is reset at the start and closed at the end, also when it was passed in; a plant
    built for another scenario is refused. ``progress``: show a tqdm bar (default: only on a
    terminal, for long runs). ``compiled``: False runs the Python loop (:func:`steps`) even
    where the compiled one applies (the built-in controller on the ideal plant,
    docs/compiled-loop.md), with the same trace bit for bit: for comparing the two paths, as
    ``wmr bench`` does. Raises DivergedError (with the partial trace) or PluginError.
    """
    if not isinstance(compiled, bool):
        raise ConfigError(f"compiled: expected True or False, got {compiled!r}")
    if isinstance(plant, str):
        from wmr.plants import make_plant

        plant = make_plant(plant, scenario, **plant_options)
    try:
        if controller is None:
            from wmr.control.paper_controller import make_controller

            controller = make_controller(scenario, scenario.nominal.of(plant.robot))
        if compiled and _compiled(scenario, plant, controller):
            return _compiled_run(scenario, plant, controller, progress)
        core = steps(scenario, plant, controller, progress=progress)
        try:
            next(core)  # with a controller the core runs to its end in one go
        except StopIteration as stop:
            return stop.value
        raise AssertionError("the loop yielded although it drives its controller")
    finally:
        plant.close()


def _compiled(sc: Scenario, plant: Plant, controller) -> bool:
    """Whether the run goes through a compiled loop (:mod:`wmr.kernel`): the built-in
    controller of a kernel structure with a torque source, no sensors, a reference whose table
    fits (:func:`wmr.kernel.pack.tables_fit`), on the ideal plant or on MuJoCo (not filmed; its
    library found; an actuator delay in its own buffers); the rest: :func:`steps`."""
    from wmr.control.observers import OBSERVERS
    from wmr.kernel.pack import compiled, tables_fit
    from wmr.plants.ideal import IdealPlant

    if type(plant) is not IdealPlant and not _mujoco_compiled(plant):
        return False
    return (
        is_builtin(controller)
        and "reset" not in vars(controller)  # a patched instance: its own methods run
        and plant.actuator.kind == "torque"
        and compiled(sc)
        and not sc.sensors.active
        # the ideal plant's delay is the kernel's; MuJoCo's must be its history buffers'
        and (
            type(plant) is IdealPlant
            or plant.input_delay == plant.actuator.spec.delay_steps(sc.control_dt)
        )
        and tables_fit((sc,))
        and abs(plant.dt - sc.control_dt) <= 1e-12 * sc.control_dt
        # the controller is the scenario's own, untouched (the kernel packs the scenario)
        and controller.scenario == sc
        and controller.robot == sc.nominal.of(plant.robot)
        and all(type(o) is OBSERVERS.factory(sc.observer.kind) for o in controller.observers)
        # a law of the built-in factories with the scenario's gains (wmr.control.laws)
        and (
            controller.law is None
            or getattr(controller.law, "kernel", None)
            == (sc.tracking.law, *(float(g) for g in sc.tracking.rho))
        )
    )


def _mujoco_compiled(plant: Plant) -> bool:
    """A MuJoCo plant the compiled loop steps: the plain plant class, not filmed."""
    plants = sys.modules.get("wmr.plants.mujoco")  # never imported: not a MuJoCo plant
    if plants is None or type(plant) is not plants.MujocoPlant or plant.frame_callback:
        return False
    from wmr.kernel.mujoco_runs import available

    return available()


def _compiled_run(sc: Scenario, plant: Plant, controller, progress) -> Trace:
    """:func:`run` through the compiled loop, a batch of one (:class:`wmr.kernel.runs.
    IdealRuns` or :class:`wmr.kernel.mujoco_runs.MujocoRuns`): the trace, DivergedError (with
    the partial trace) as :func:`steps` gives."""
    plant.check_scenario(sc)
    n, every = sc.steps, sc.record_every
    robot = sc.nominal.of(plant.robot)
    pose = initial_pose(sc)
    try:
        plant.reset(pose, sc.initial.v, sc.initial.omega)
    except DivergedError as exc:  # the state the scenario starts from: bad input
        raise ConfigError(
            f"initial: the {plant.name} plant cannot start there: {exc.cause}"
        ) from None
    if plant.name == "mujoco":
        from wmr.kernel.mujoco_runs import MujocoRuns

        runs = MujocoRuns([sc], [plant], [robot], keep=(0,), noise_chunk=_CHUNK, nthread=1)
        runs.adopt(0)  # the plant just reset
        chunk = _CHUNK  # MuJoCo's warnings polled as often as the Python loop polls them
    else:
        from wmr.kernel.runs import IdealRuns

        runs = IdealRuns([sc], [plant.robot], [robot], keep=(0,), noise_chunk=_CHUNK)
        runs.reset(np.array(pose, dtype=float).reshape(3, 1), [[sc.initial.v], [sc.initial.omega]])
        chunk = 50 * _CHUNK
    bar = _progress(n, progress, f"{sc.name} [{plant.name}]")
    for k0, k1 in runs.chunks(chunk):
        runs.advance(k0, k1)
        if bar is not None:
            bar.update(min(n, k1) - bar.n)
        if runs.status[0] >= 0:
            break
    if bar is not None:
        bar.close()
    arrays = dict(runs.signals(0))
    for name in plant.extra_signals:  # what the plant derives after the run (MuJoCo's slip)
        arrays.setdefault(name, np.zeros(n // every + 1))
    if runs.status[0] >= 0:
        exc, j = runs.error(0)
        exc.trace = partial(sc, plant, controller, arrays, j)
        raise exc
    finalize(plant, arrays, n // every + 1, robot, derived_clip(plant.actuator), sc)
    return Trace(arrays, metadata(sc, plant, controller, n))


def steps(
    sc: Scenario,
    plant: Plant,
    controller=None,
    *,
    external: bool = False,
    progress: bool | None = None,
):
    """The loop, as a generator. With ``external=False`` it calls ``controller``'s ``reset``,
    ``compute`` and ``applied`` itself and runs to the end in one ``next()``, returning
    (StopIteration) the :class:`~wmr.trace.Trace`. With ``external=True`` it yields the
    :class:`~wmr.api.Measurement` of each control step and is sent the wheel torques
    ``(tau_r, tau_l)`` [N m] for it (an agent: :mod:`wmr.envs`); ``controller`` (optional)
    then only contributes its ``signals`` (``bind``/``record``) and metadata."""
    dt = sc.control_dt
    if abs(plant.dt - dt) > 1e-12 * dt:
        raise ConfigError(
            f"control_dt: the scenario's {dt} s differs from the {plant.dt} s "
            f"the plant was built for"
        )
    plant.check_scenario(sc)
    n = sc.steps
    every = sc.record_every
    n_rec = n // every + 1
    traj = sc.mode == "trajectory"
    robot = sc.nominal.of(plant.robot)  # the controller's model of the robot ([nominal])
    actuator = plant.actuator
    drive_act = actuator.drive
    # The torque source is a clip: inlined below (a call per step costs ~0.1 us); every other
    # actuator goes through its drive().
    clip = actuator.kind == "torque"
    lo, hi = actuator.torque_range(0.0)
    label = label_of(controller)  # of None (an agent's run, nothing recorded): never shown
    # the built-in controller's torques are trusted floats; a plug-in's, and an agent's in
    # external mode (whatever controller records), are checked
    checked = external or not is_builtin(controller)
    source = "agent" if external else label  # whose torques a bad one is reported as
    if not external and controller is None:
        raise ConfigError("controller: the loop needs a controller (or external=True)")
    # what the controller declares (wmr.api.Controller): checked before anything runs
    channels = False
    if not external:
        check_modes(controller, sc.mode, label)
        channels = channels_out(controller, label)

    noisy = sc.noise.active
    # [sensors] and [actuator] delay (wmr.scenario.sensors): off, the loop below is today's exactly
    sensing = sc.sensors.active
    odometry = sensing and sc.sensors.pose != "truth"
    act_delay = actuator.spec.delay_steps(dt)
    ctrl_signals = signals_of(controller, label)
    names = (
        LOOP_SIGNALS
        + (TRAJECTORY_SIGNALS if traj else ())
        + (NOISE_SIGNALS if noisy or sensing else ())
        + (POSE_SIGNALS if odometry else ())
        + ctrl_signals
        + plant.extra_signals
    )
    if len(set(names)) != len(names):
        clash = sorted({s for s in names if names.count(s) > 1})
        raise PluginError(
            f"controller: {label} records signal(s) {', '.join(clash)} that the "
            f"loop or the plant records already"
        )
    arrays = {name: np.zeros(n_rec) for name in names}
    plant.bind(arrays)
    record_ctrl = None
    if ctrl_signals:
        try:
            controller.bind({k: arrays[k] for k in ctrl_signals})
        except FAULTS as exc:
            raise controller_error(controller, 0, dt, exc) from exc
    # Writes go through memoryviews of the arrays: item assignment of a Python float is ~40 %
    # cheaper than numpy's __setitem__ (measured), and it is the bulk of the per-step cost.
    (a_t, a_x, a_y, a_th, a_v, a_w, a_tr, a_tl, a_tra, a_tla, a_dv, a_dw) = (
        memoryview(arrays[k]) for k in LOOP_SIGNALS
    )
    meas = Measurement(dt=dt, robot=robot, mode=sc.mode, actuator=actuator)
    if channels:  # outputs = "channels": the nominal model's wheel map (wmr.dynamics)
        r_nom = robot.r
        R_nom = robot.R
        half_r = 0.5 * r_nom
    if traj:
        a_xr, a_yr, a_thr, a_xe, a_ye, a_the = (memoryview(arrays[k]) for k in TRAJECTORY_SIGNALS)
        ref_pose = sc.reference.pose
        # the circle's v_r, omega_r are constants, set once; any other reference's change
        # with time and are set per step (wmr.scenario.paths)
        varying = sc.reference.varying
        ref_motion = sc.reference.motion
        if not varying:
            meas.v_r, meas.omega_r = sc.reference.v, sc.reference.omega
    else:
        ref_at = sc.reference.at
    record_plant = plant.record if plant.extra_signals else None
    if noisy:
        # Drawn a chunk at a time as plain floats (no per-step generator call or numpy
        # scalar), interleaved (v, omega) per step: the noise at step k does not depend on the
        # run's duration, and memory stays O(chunk).
        rng = np.random.default_rng(sc.noise.seed)
        noise_std = np.array([sc.noise.v, sc.noise.omega])
    if noisy or sensing:
        a_vm, a_wm = memoryview(arrays["v_meas"]), memoryview(arrays["omega_meas"])
    if sensing:
        from wmr.scenario.sensors import Sensors

        sensors = Sensors(sc.sensors, plant, robot, dt)
        sense = sensors.measure
        if odometry:
            a_xm, a_ym, a_thm = (memoryview(arrays[k]) for k in POSE_SIGNALS)
    if act_delay:
        # the inputs (and applied torques) of the last act_delay commands, oldest first at
        # index k % act_delay: a plant with the delay in its own state (MuJoCo's history
        # buffers) is given today's input, any other the one of k - act_delay
        ring = [(0.0, 0.0)] * act_delay
        native = getattr(plant, "input_delay", 0) == act_delay
        applied_torque = actuator.applied_torque

    applied = None
    try:
        plant.reset(initial_pose(sc), sc.initial.v, sc.initial.omega)
    except DivergedError as exc:  # the state the scenario starts from: bad input
        raise ConfigError(
            f"initial: the {plant.name} plant cannot start there: {exc.cause}"
        ) from None
    if sensing:
        sensors.reset()
    poll = plant.poll
    bar = _progress(n, progress, f"{sc.name} [{plant.name}]")
    j = -1  # last record index written
    try:
        for chunk in range(0, n + 1, _CHUNK):
            if noisy:
                noise = (rng.standard_normal((_CHUNK, 2)) * noise_std).tolist()
            for k in range(chunk, min(n + 1, chunk + _CHUNK)):
                # 1. measure
                t = k * dt
                v = plant.v
                w = plant.omega
                if noisy:
                    nv, nw = noise[k - chunk]
                    v += nv
                    w += nw
                x = plant.x
                y = plant.y
                th = plant.theta
                meas.t = t
                meas.step = k
                if sensing:  # what the sensors make of the plant's state (delayed)
                    v, w, xm, ym, thm, w_r, w_l = sense()
                    if noisy:
                        v += nv
                        w += nw
                    meas.x = xm
                    meas.y = ym
                    meas.theta = thm
                    meas.wheel_speed_r = w_r
                    meas.wheel_speed_l = w_l
                else:
                    meas.x = x
                    meas.y = y
                    meas.theta = th
                    w_r = meas.wheel_speed_r = plant.wheel_speed_r
                    w_l = meas.wheel_speed_l = plant.wheel_speed_l
                meas.v = v
                meas.omega = w
                if traj:
                    if varying:
                        x_r, y_r, th_r, meas.v_r, meas.omega_r = ref_motion(t)
                    else:
                        x_r, y_r, th_r = ref_pose(t)
                    x_e, y_e, th_e = pose_error(x, y, th, x_r, y_r, th_r)
                    meas.x_r = x_r
                    meas.y_r = y_r
                    meas.theta_r = th_r
                    if sensing:  # the controller's error is of the pose it sees
                        meas.x_e, meas.y_e, meas.theta_e = pose_error(xm, ym, thm, x_r, y_r, th_r)
                    else:
                        meas.x_e = x_e
                        meas.y_e = y_e
                        meas.theta_e = th_e
                else:
                    meas.v_ref, meas.omega_ref, meas.v_ref_rate, meas.omega_ref_rate = ref_at(t)
                # 2. compute
                if external:
                    tau = yield meas
                else:
                    try:  # (a try block costs nothing until something raises)
                        if k == 0:
                            controller.reset(meas)
                            # after reset: a controller may build its per-run methods there
                            compute = controller.compute
                            applied = controller.applied
                            # a no-op applied() (the protocol's default) is not called
                            if getattr(
                                type(controller), "applied", None
                            ) is Controller.applied and "applied" not in vars(controller):
                                applied = None
                            record_ctrl = controller.record if ctrl_signals else None
                        tau = compute(meas)
                    except FAULTS as exc:
                        raise controller_error(controller, k, dt, exc) from exc
                if checked:
                    tau_r, tau_l = checked_torques(tau, source, k, dt, channels)
                else:
                    tau_r, tau_l = tau
                if channels:  # (tau_v, tau_w) -> wheels: wmr.dynamics.channel_to_wheel inlined
                    tau_r, tau_l = (
                        half_r * (tau_r + tau_l / R_nom),
                        half_r * (tau_r - tau_l / R_nom),
                    )
                if tau_r - tau_r != 0.0 or tau_l - tau_l != 0.0:  # NaN or inf (cheap test)
                    raise DivergedError(
                        t, k, f"non-finite wheel torque ({tau_r!r}, {tau_l!r}) from the controller"
                    )
                # 3. actuate, record
                if clip:
                    u_r = ta_r = hi if tau_r > hi else (lo if tau_r < lo else tau_r)
                    u_l = ta_l = hi if tau_l > hi else (lo if tau_l < lo else tau_l)
                else:
                    u_r, u_l, ta_r, ta_l = drive_act(tau_r, tau_l, w_r, w_l)
                if act_delay:
                    # the controller keeps seeing its own command's clip (it does not know the
                    # delay); the wheels get the input of k - act_delay, at today's speed
                    slot = k % act_delay
                    p_r, p_l = ring[slot]
                    ring[slot] = (u_r, u_l)
                    if not native:
                        u_r, u_l = p_r, p_l
                    da_r = applied_torque(p_r, plant.wheel_speed_r)
                    da_l = applied_torque(p_l, plant.wheel_speed_l)
                if k % every == 0:
                    j = k // every
                    a_t[j] = t
                    a_x[j] = x
                    a_y[j] = y
                    a_th[j] = th
                    a_v[j] = plant.v
                    a_w[j] = plant.omega
                    a_tr[j] = tau_r
                    a_tl[j] = tau_l
                    if act_delay:
                        a_tra[j] = da_r
                        a_tla[j] = da_l
                    elif not clip:  # the clipped command is derived after the run
                        a_tra[j] = ta_r
                        a_tla[j] = ta_l
                    a_dv[j] = plant.d_v
                    a_dw[j] = plant.d_w
                    if traj:
                        a_xr[j] = x_r
                        a_yr[j] = y_r
                        a_thr[j] = th_r
                        a_xe[j] = x_e
                        a_ye[j] = y_e
                        a_the[j] = th_e
                    if noisy or sensing:
                        a_vm[j] = v
                        a_wm[j] = w
                    if odometry:
                        a_xm[j] = xm
                        a_ym[j] = ym
                        a_thm[j] = thm
                    if ctrl_signals:
                        try:
                            if record_ctrl is None:  # external mode: after the agent's reset
                                record_ctrl = controller.record
                            record_ctrl(j)
                        except FAULTS as exc:
                            raise controller_error(controller, k, dt, exc) from exc
                    if record_plant is not None:
                        record_plant(j, tau_r, tau_l)
                if k == n:
                    break
                # 4. advance; 5. applied
                plant.step(u_r, u_l)
                meas.tau_r_applied = ta_r
                meas.tau_l_applied = ta_l
                if applied is not None:
                    try:
                        if channels:  # wmr.dynamics.wheel_to_channel inlined
                            applied((ta_r + ta_l) / r_nom, (ta_r - ta_l) * R_nom / r_nom)
                        else:
                            applied(ta_r, ta_l)
                    except FAULTS as exc:
                        raise controller_error(controller, k, dt, exc) from exc
            if bar is not None:
                bar.update(min(n, chunk + _CHUNK) - bar.n)
            poll()
    except DivergedError as exc:
        if bar is not None:
            bar.close()
        if exc.trace is None:
            exc.trace = partial(sc, plant, controller, arrays, j)
        raise
    if bar is not None:
        bar.close()
    finalize(plant, arrays, n_rec, robot, derived_clip(actuator), sc)
    return Trace(arrays, metadata(sc, plant, controller, n))
