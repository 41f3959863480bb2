"""The closed loop: the only place that steps time.

``run(scenario, plant)`` drives any :class:`~wmr.plants.base.Plant` with the paper's controller
and observer at a fixed control rate and returns a :class:`~wmr.trace.Trace`. Per control step
k (t_k = k dt):

1. read the plant's measurements (v, omega, pose), plus seeded measurement noise if asked
   (``v``, ``omega`` in the trace are the plant's; ``v_meas``, ``omega_meas`` what the
   controller saw);
2. velocity mode: the reference ``v_d(t_k), omega_d(t_k)``; trajectory mode: the pose error
   (eq. 32) against the reference robot (eq. 31) and the kinematic law (eqs. 34-35);
3. ``e' = v - v_d`` and ``e = integral(e')`` (trapezoidal rule over the samples);
4. the observer's ``delta_hat`` and eq. 22's ``tau`` per channel, mapped to wheel torques;
5. record, update the observers with the held ``tau``, advance the plant one step.

``delta = d + m v_d'`` (the injected lumped disturbance, known in simulation only) is recorded
for scoring; the controller never sees it. In trajectory mode ``v_d'`` of the sampled command is
its backward difference, the rate the sampled loop actually experiences. It is the whole truth
on the ideal plant without payload events; what the nominal model does not explain beyond it
(payload inertia, slope gravity, contact effects on MuJoCo) is measured after the run by
:func:`wmr.analysis.effective_disturbance`.

The per-step path uses only scalar float math and writes into preallocated arrays.
"""

from __future__ import annotations

import sys

import numpy as np

from wmr.controllers import LAWS
from wmr.dynamics import pose_error, pose_from_error
from wmr.errors import ConfigError
from wmr.observers import make_observer
from wmr.plants.base import Plant
from wmr.scenario import Scenario
from wmr.trace import BASE_SIGNALS, TRAJECTORY_SIGNALS, Trace

_CHUNK = 2000  # control steps between progress-bar updates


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


def run(scenario: Scenario, plant: Plant | str = "ideal", *, progress: bool | None = None,
        **plant_options) -> Trace:
    """Run ``scenario`` in closed loop on ``plant`` (a Plant, or ``"ideal"`` / ``"mujoco"``).

    The plant is reset at the start and closed at the end, also when it was passed in.
    ``progress``: show a tqdm bar (default: only on a terminal, for long runs).
    """
    if isinstance(plant, str):
        from wmr.plants import make_plant

        plant = make_plant(plant, scenario, **plant_options)
    try:
        return _run(scenario, plant, progress)
    finally:
        plant.close()


def _run(sc: Scenario, plant: Plant, progress: bool | None) -> Trace:
    dt = sc.control_dt
    if abs(plant.dt - dt) > 1e-12 * dt:
        raise ConfigError(f"control_dt: the scenario's {dt} s differs from the {plant.dt} s "
                          f"the plant was built for")
    n = sc.steps
    every = sc.record_every
    n_rec = n // every + 1
    traj = sc.mode == "trajectory"
    robot = plant.robot
    m_v, m_w = robot.m_v, robot.m_w
    half_r = 0.5 * robot.r
    inv_R = 1.0 / robot.R
    kp_v, kp_w = sc.gains.kp
    kd_v, kd_w = sc.gains.kd
    obs_v = make_observer(sc.observer, 0, m_v, dt)
    obs_w = make_observer(sc.observer, 1, m_w, dt)
    est_v, upd_v = obs_v.estimate, obs_v.update
    est_w, upd_w = obs_w.estimate, obs_w.update

    noisy = sc.noise.active
    noise_signals = ("v_meas", "omega_meas") if noisy else ()
    names = BASE_SIGNALS + (TRAJECTORY_SIGNALS if traj else ()) + noise_signals + plant.extra_signals
    arrays = {name: np.zeros(n_rec) for name in names}
    plant.bind(arrays)
    # Writes go through memoryviews of the arrays: item assignment of a Python float is ~40 %
    # cheaper than numpy's __setitem__ (measured), and it is the bulk of the per-step cost.
    (a_t, a_x, a_y, a_th, a_v, a_w, a_vr, a_wr, a_ev, a_dev, a_ew, a_dew, a_tv, a_tw, a_tr,
     a_tl, a_dv, a_dw, a_delv, a_delw, a_dhv, a_dhw) = (memoryview(arrays[k]) for k in BASE_SIGNALS)
    if traj:
        a_xr, a_yr, a_thr, a_xe, a_ye, a_the = (memoryview(arrays[k]) for k in TRAJECTORY_SIGNALS)
        ref_pose = sc.reference.pose
        law = LAWS[sc.tracking.law]
        rho1, rho2, rho3 = sc.tracking.rho
        v_r, w_r = sc.reference.v, sc.reference.omega
    else:
        ref_at = sc.reference.at
    record_plant = plant.record
    if noisy:
        # Drawn a chunk at a time as plain floats (no per-step generator call or numpy
        # scalar), interleaved (v, omega) per step: the noise at step k does not depend on the
        # run's duration, and memory stays O(chunk).
        rng = np.random.default_rng(sc.noise.seed)
        noise_std = np.array([sc.noise.v, sc.noise.omega])
        a_vm, a_wm = memoryview(arrays["v_meas"]), memoryview(arrays["omega_meas"])

    plant.reset(initial_pose(sc), sc.initial.v, sc.initial.omega)
    e_v = e_w = 0.0
    de_v_prev = de_w_prev = 0.0
    vd_prev = wd_prev = 0.0
    half_dt = 0.5 * dt
    inv_dt = 1.0 / dt
    bar = _progress(n, progress, f"{sc.name} [{plant.name}]")

    for chunk in range(0, n + 1, _CHUNK):
        if noisy:
            noise = (rng.standard_normal((_CHUNK, 2)) * noise_std).tolist()
        for k in range(chunk, min(n + 1, chunk + _CHUNK)):
            t = k * dt
            v = plant.v
            w = plant.omega
            if noisy:
                nv, nw = noise[k - chunk]
                v += nv
                w += nw
            if traj:
                x_r, y_r, th_r = ref_pose(t)
                x_e, y_e, th_e = pose_error(plant.x, plant.y, plant.theta, x_r, y_r, th_r)
                v_d, w_d = law(x_e, y_e, th_e, v_r, w_r, rho1, rho2, rho3)
                if k == 0:
                    vd_prev, wd_prev = v_d, w_d
                rate_v = (v_d - vd_prev) * inv_dt
                rate_w = (w_d - wd_prev) * inv_dt
                vd_prev, wd_prev = v_d, w_d
            else:
                v_d, w_d, rate_v, rate_w = ref_at(t)
            de_v = v - v_d
            de_w = w - w_d
            if k == 0:
                obs_v.reset(de_v)
                obs_w.reset(de_w)
            else:
                e_v += half_dt * (de_v_prev + de_v)
                e_w += half_dt * (de_w_prev + de_w)
            dh_v = est_v(de_v)
            dh_w = est_w(de_w)
            tau_v = dh_v - (kp_v * e_v + kd_v * de_v)  # eq. 22
            tau_w = dh_w - (kp_w * e_w + kd_w * de_w)
            tau_r = half_r * (tau_v + tau_w * inv_R)
            tau_l = half_r * (tau_v - tau_w * inv_R)
            if k % every == 0:
                j = k // every
                a_t[j] = t
                a_x[j] = plant.x
                a_y[j] = plant.y
                a_th[j] = plant.theta
                a_v[j] = plant.v
                a_w[j] = plant.omega
                a_vr[j] = v_d
                a_wr[j] = w_d
                a_ev[j] = e_v
                a_dev[j] = de_v
                a_ew[j] = e_w
                a_dew[j] = de_w
                a_tv[j] = tau_v
                a_tw[j] = tau_w
                a_tr[j] = tau_r
                a_tl[j] = tau_l
                a_dv[j] = plant.d_v
                a_dw[j] = plant.d_w
                a_delv[j] = plant.d_v + m_v * rate_v
                a_delw[j] = plant.d_w + m_w * rate_w
                a_dhv[j] = dh_v
                a_dhw[j] = dh_w
                if traj:
                    a_xr[j] = x_r
                    a_yr[j] = y_r
                    a_thr[j] = th_r
                    a_xe[j] = x_e
                    a_ye[j] = y_e
                    a_the[j] = th_e
                if noisy:
                    a_vm[j] = v
                    a_wm[j] = w
                record_plant(j, tau_r, tau_l)
            if k == n:
                break
            upd_v(tau_v, de_v)
            upd_w(tau_w, de_w)
            de_v_prev = de_v
            de_w_prev = de_w
            plant.step(tau_r, tau_l)
        if bar is not None:
            bar.update(min(n, chunk + _CHUNK) - bar.n)
    if bar is not None:
        bar.close()

    plant.finalize(arrays, n_rec)
    meta = {"scenario": sc.name, "mode": sc.mode, "control_dt": dt, "steps": n,
            "record_every": every, "m_v": m_v, "m_w": m_w, "r": robot.r, "R": robot.R,
            "d": robot.d, **plant.metadata()}
    return Trace(arrays, meta)
