"""The replay of a log on a :class:`wmr.identify.mjcf_model.Problem` and its residual, in
``mujoco.sysid``'s terms (for :func:`wmr.identify.mjcf.fit`).

**The replay.** The log's wheel commands (applied torques as a ``motor``'s ctrl, or a voltage
log's voltages as the ``dcmotor``'s), held over each sample (zero-order hold, as the loop
does: ``substeps`` physics steps per sample), from the log's first state (the plant's reset:
at rest on the floor at the first pose, with the first ``v`` and ``omega``), rolled out by
``sysid.model_residual`` (``mujoco.rollout``).

**The residual** compares, at every sample after the first, what the log holds with what the
rolled-out state gives: the wheel speeds as the log defines them for a run
(:func:`wmr.identify.log.from_trace`: ``(v +- R omega) / r`` from the body's velocity at P, so
a real robot's encoders differ by the tyre creep), the yaw rate about the body's z axis, and
the pose (x, y of P, unwrapped yaw) if logged; each signal divided by its spread over the
log, so that rad/s and metres weigh alike.
"""

from __future__ import annotations

import math

import numpy as np

from wmr.identify.mjcf_model import Problem, wheel_actuators

#: a signal's spread below this floor [its unit] is taken as the floor (a constant signal)
SPREAD_FLOOR = 1e-6
#: a non-finite residual entry (a diverged rollout) is replaced by this (the optimizer keeps
#: away from it instead of stopping on a NaN)
DIVERGED_RESIDUAL = 1e3


# --- the rollout and the residual ------------------------------------------------------------


def _signals(log) -> list[tuple[str, str, np.ndarray]]:
    out = [
        ("wheel_speed_r", "rad/s", log.wheel_speed_r),
        ("wheel_speed_l", "rad/s", log.wheel_speed_l),
        ("gyro_z", "rad/s", log.gyro_z),
    ]
    if log.pose is not None:
        out += list(zip(("x", "y", "theta"), ("m", "m", "rad"), log.pose, strict=True))
    return out


class Replay:
    """The measured trajectory in sysid's terms and the residual of a rollout against it."""

    def __init__(self, prob: Problem):
        import mujoco
        from mujoco import sysid

        from wmr import model as M

        log, base = prob.log, prob.base_model
        self.prob = prob
        names = M._names_for(base)
        j = M._free_joint(base, names)
        self._qadr = int(base.jnt_qposadr[j])
        self._vadr = int(base.jnt_dofadr[j])
        self._nq = base.nq
        robot = M.reduced_inertia(base)
        r, R = robot.r, robot.R
        x0, y0, th0 = (float(p[0]) for p in log.pose) if log.pose is not None else (0.0,) * 3
        v0, w0 = float(log.v[0]), float(log.omega[0])
        self._th0 = th0
        # the plant's reset (wmr.plants.mujoco.MujocoPlant.reset): at rest on the floor
        qpos = M.initial_qpos(base, x0, y0, th0)
        qvel = np.zeros(base.nv)
        qvel[self._vadr : self._vadr + 6] = (v0 * math.cos(th0), v0 * math.sin(th0), 0, 0, 0, w0)
        qvel[base.jnt_dofadr[base.joint(names.wheel_right_joint).id]] = (v0 + w0 * R) / r
        qvel[base.jnt_dofadr[base.joint(names.wheel_left_joint).id]] = (v0 - w0 * R) / r
        initial = sysid.create_initial_state(base, qpos, qvel)
        a, b = (log.tau_r, log.tau_l) if log.has_torques else (log.u_r, log.u_l)
        ctrl = np.zeros((len(log.t), base.nu))
        ar, al = wheel_actuators(base)
        ctrl[:, ar], ctrl[:, al] = a, b
        s = prob.substeps
        h = float(base.opt.timestep)
        # zero-order hold: sample k's command over its s physics steps; the rollout drops the
        # last row (sysid: no measurement follows it)
        ctrl = np.repeat(ctrl, s, axis=0)
        times = log.t[0] + h * np.arange(len(ctrl))
        control = sysid.TimeSeries(times, ctrl, sysid.TimeSeries.compute_all_control_mapping(base))
        # state row i is after physics step i + 1: sample k (k >= 1) is row k s - 1
        self._rows = s * np.arange(1, len(log.t)) - 1
        sig = _signals(log)
        self.signal_names = [n for n, _, _ in sig]
        self.units = [u for _, u, _ in sig]
        data = np.column_stack([y[1:] for _, _, y in sig])
        self._scale = np.array(
            [max(float(np.sqrt(np.mean((y - y.mean()) ** 2))), SPREAD_FLOOR) for _, _, y in sig]
        )
        self.mapping = {
            n: (sysid.SignalType.CustomObs, np.array([i])) for i, n in enumerate(self.signal_names)
        }
        self.measured = sysid.TimeSeries(log.t[1:], data, self.mapping)
        self.trajectory = sysid.SystemTrajectory(
            model=base, control=control, sensordata=self.measured, initial_state=initial, state=None
        )
        self._r, self._R = log.wheel_radius, log.half_track
        self._mj = mujoco

    def predict(self, state: np.ndarray) -> np.ndarray:
        """The logged signals from a rollout's state rows (time, qpos, qvel, ...)."""
        st = state[self._rows]
        qpos = st[:, 1 : 1 + self._nq]
        qvel = st[:, 1 + self._nq :]
        qa, va = self._qadr, self._vadr
        qw, qx, qy, qz = (qpos[:, qa + 3 + i] for i in range(4))
        # the body's x axis (heading) from its quaternion; v: P's velocity along it (the
        # velocimeter at P); omega: the body-frame yaw rate (the gyro at P)
        hx = 1.0 - 2.0 * (qy * qy + qz * qz)
        hy = 2.0 * (qx * qy + qw * qz)
        hz = 2.0 * (qx * qz - qw * qy)
        v = hx * qvel[:, va] + hy * qvel[:, va + 1] + hz * qvel[:, va + 2]
        w = qvel[:, va + 5]
        cols = [(v + self._R * w) / self._r, (v - self._R * w) / self._r, w]
        if self.prob.log.pose is not None:
            yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            raw0 = math.remainder(self._th0, 2.0 * math.pi)
            theta = np.unwrap(np.concatenate([[raw0], yaw]))[1:] + (self._th0 - raw0)
            cols += [qpos[:, qa], qpos[:, qa + 1], theta]
        return np.column_stack(cols)

    def modify_residual(self, params, pred, measured, model, return_pred_all, state=None):
        """sysid's ``ModifyResidualFn``: the weighted residual of the rollout ``state``."""
        from mujoco import sysid

        p = self.predict(state)
        res = ((p - self.measured.data) / self._scale).ravel(order="F")
        res = np.where(np.isfinite(res), res, DIVERGED_RESIDUAL)
        ts = sysid.TimeSeries(self.measured.times, p, self.mapping)
        return res, ts, self.measured

    def residual_fn(self, x, params, return_pred_all: bool = False):
        """sysid's residual callable (as :func:`mujoco.sysid.build_residual_fn` returns)."""
        from mujoco import sysid

        res, pred, meas = sysid.model_residual(
            x,
            params,
            self.prob.build,
            self.trajectory,
            modify_residual=self.modify_residual,
            n_threads=1,
            return_pred_all=return_pred_all,
            resample_true=False,
        )
        return [res], pred, meas
