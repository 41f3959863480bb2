"""The MuJoCo contact-physics plant: the MJCF robot of ``models/`` on a floor.

Every control step the loop's wheel torques are written to the two motors and held for an
integer number of physics substeps. The disturbance enters as a wrench on the chassis through
``xfrc_applied`` (world frame, at the chassis COM), rewritten every substep from the current
body axes: force ``-d_v`` along the heading, torque ``-d_w`` about the body's z axis (the
reduced model's sign convention, ``m_v v' = tau_v - d_v``).

Measurements come from the MJCF sensors only. The controller's v and omega come from either
the chassis velocimeter and gyro at P (``velocity_source = "body"``) or wheel-encoder odometry
(``"encoders"``: ``v = r (w_r + w_l) / 2``, ``omega = r (w_r - w_l) / (2 R)``); both are recorded,
so wheel slip shows as their difference. The pose (x, y, theta of P) comes from the site's
frame sensors (a motion-capture-like ground truth), with theta unwrapped.

Hot path: cached views and indices, writes in place, no named lookups and no array allocation
(one ``tolist()`` of the sensor data and of the chassis rotation per step: plain floats are
cheaper to work with than numpy scalars).
"""

from __future__ import annotations

import math
import operator

import mujoco

from wmr import model as M
from wmr.actuators import ActuatorSpec
from wmr.errors import ConfigError
from wmr.plants.base import SPEED_ENVELOPE, YAW_RATE_ENVELOPE, Plant, envelope_cause
from wmr.plants.mujoco_actuators import (  # noqa: F401  (dcmotor_xml: re-exported)
    configure_wheel_actuators,
    dcmotor_xml,
)

# the DC motor's resolvability (wmr.plants.resolution); check_resolved and check_scenario are
# documented names of this module too (wmr.batch.spec imports check_scenario from here)
from wmr.plants.resolution import (  # noqa: F401  (check_scenario: re-exported)
    check_integrator,
    check_resolved,
    check_scenario,
)
from wmr.plants.scene import native_delay
from wmr.scenario import VELOCITY_SOURCES
from wmr.scenario.disturbances import first_integrals, split_channels

#: The envelope as the per-step check compares it (squares: one multiply, no abs()).
_V2 = SPEED_ENVELOPE**2
_W2 = YAW_RATE_ENVELOPE**2
_TILT_DEG = 60.0  # MujocoPlant.TILT_ENVELOPE_DEG
_TILT_Q2 = 0.5 * (1.0 - math.cos(math.radians(_TILT_DEG)))  # qx^2 + qy^2 at that tilt
_FLOOR_Z = -0.5  # MujocoPlant.FLOOR_ENVELOPE_Z [m]
_U2 = mujoco.mjMAXVAL**2  # MuJoCo refuses |ctrl| > mjMAXVAL (1e10)

_mj_step1 = mujoco.mj_step1  # module-level aliases: the hot path skips two attribute lookups
_mj_step2 = mujoco.mj_step2

# Warning names in index order (mjWARN_INERTIA = 0, ...), for readable reports.
_WARNINGS = [
    name
    for name, _ in sorted(mujoco.mjtWarning.__members__.items(), key=lambda kv: int(kv[1]))
    if name != "mjNWARNING"
]


def input_cause(u_r: float, u_l: float) -> str:
    """Why actuator inputs MuJoCo would zero end the run (the compiled loop says it too)."""
    return (
        f"actuator input ({u_r:.4g}, {u_l:.4g}) beyond MuJoCo's "
        f"{mujoco.mjMAXVAL:g} (the commanded torque or voltage)"
    )


def _is_torque_motor(m: mujoco.MjModel, a: int) -> bool:
    """Whether actuator ``a`` of ``m`` applies its ctrl as the joint torque: MuJoCo's ``motor``
    (a fixed unit gain, no bias, no activation dynamics, gear 1 on the joint)."""
    return (
        int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
        and float(m.actuator_gainprm[a][0]) == 1.0
        and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
        and int(m.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
        and list(m.actuator_gear[a]) == [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    )


class MujocoPlant(Plant):
    """MuJoCo plant of a compiled scene.

    Args:
        mj_model: The compiled scene (:func:`wmr.model.compile_scene`).
        control_dt: Control period [s]; must be an integer multiple of the physics timestep.
        disturbances: Disturbance specs (as for the ideal plant).
        velocity_source: ``"body"`` (velocimeter + gyro) or ``"encoders"`` (wheel odometry).
        robot: The reduced model of ``mj_model`` (:func:`wmr.model.reduced_inertia`) where
            the caller has it; None computes it.
    """

    name = "mujoco"
    # Recorded every step (raw sensor readings) ...
    RAW_SIGNALS = ("wheel_speed_r", "wheel_speed_l", "v_body", "omega_body", "v_lat", "z")
    # ... and derived from them once after the run (vectorized, off the hot path):
    # odometry and slip = body - odometry.
    DERIVED_SIGNALS = ("v_enc", "omega_enc", "slip_v", "slip_w")
    extra_signals = RAW_SIGNALS + DERIVED_SIGNALS
    VELOCITY_SOURCES = VELOCITY_SOURCES

    #: Tilt of the chassis' z axis from the vertical beyond which the robot has tipped over
    #: (cos 60 deg = 0.5: 1 - 2 (qx^2 + qy^2) < 0.5), and the depth below the floor that
    #: means it fell through [m]: both end the run as diverged.
    TILT_ENVELOPE_DEG = _TILT_DEG
    FLOOR_ENVELOPE_Z = _FLOOR_Z

    def __init__(
        self,
        mj_model: mujoco.MjModel,
        control_dt: float,
        disturbances=(),
        velocity_source: str = "body",
        events=(),
        actuator=None,
        robot=None,
    ):
        # the caller may know the model's reduced robot (a batch: its robot models')
        robot = M.reduced_inertia(mj_model) if robot is None else robot
        self._actuator_given = actuator  # None: adopt the compiled model's motors
        super().__init__(
            robot,
            control_dt,
            events,
            ActuatorSpec(torque_limit=math.inf) if actuator is None else actuator,
        )
        if velocity_source not in self.VELOCITY_SOURCES:
            raise ConfigError(
                f"mujoco.velocity_source: {velocity_source!r} is not one of "
                f"{', '.join(repr(s) for s in self.VELOCITY_SOURCES)}"
            )
        self.velocity_source = velocity_source
        self._use_body = velocity_source == "body"
        self.model = mj_model
        # MuJoCo resets the simulation on a bad qacc/qpos/qvel (the robot would teleport to
        # the origin mid-run); disabled, the bad values propagate and the next measurement
        # ends the run as diverged (no silent reset, ever).
        mj_model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.data = mujoco.MjData(mj_model)
        h = float(mj_model.opt.timestep)
        ratio = control_dt / h
        self.substeps = int(round(ratio))
        if self.substeps < 1 or abs(ratio - self.substeps) > 1e-9 * max(1.0, ratio):
            raise ConfigError(
                f"control_dt: {control_dt!r} s is not an integer multiple of the "
                f"physics timestep {h!r} s"
            )
        self._h = h
        spec = self.actuator.spec
        check_integrator(spec, mujoco.mjtIntegrator(mj_model.opt.integrator).name)
        names = M._names_for(mj_model)
        check_resolved(
            spec,
            float(mj_model.dof_M0[mj_model.jnt_dofadr[mj_model.joint(names.wheel_right_joint).id]]),
            control_dt,
            h,
        )
        self._sig_v, self._sig_w = split_channels(disturbances)
        self._disturbed = not (self._sig_v.zero and self._sig_w.zero)
        self._first_integrals = first_integrals(self._sig_v, self._sig_w)
        sensor = {k: int(mj_model.sensor(v).adr[0]) for k, v in names.sensors.items()}
        self._i_wr = sensor["wheel_right_vel"]
        self._i_wl = sensor["wheel_left_vel"]
        self._i_vel = sensor["chassis_vel"]
        self._i_gyro = sensor["chassis_gyro"]
        self._i_pos = sensor["chassis_pos"]
        self._i_quat = sensor["chassis_quat"]
        ip, iq, iv = self._i_pos, self._i_quat, self._i_vel
        self._pick = operator.itemgetter(
            ip,
            ip + 1,
            ip + 2,
            iq,
            iq + 1,
            iq + 2,
            iq + 3,
            self._i_wr,
            self._i_wl,
            iv,
            self._i_gyro + 2,
        )
        self._pick_raw = operator.itemgetter(
            self._i_wr, self._i_wl, iv, self._i_gyro + 2, iv + 1, ip + 2
        )
        self._chassis = mj_model.body(names.chassis).id
        self._chassis_mass0 = float(mj_model.body_mass[self._chassis])
        for total in self.payload_after_steps():
            if self._chassis_mass0 + total <= mujoco.mjMINVAL:
                raise ConfigError(
                    f"event.mass: the payload events remove more than the "
                    f"chassis' {self._chassis_mass0:g} kg"
                )
        self._act_r = mj_model.actuator(names.actuator_right).id
        self._act_l = mj_model.actuator(names.actuator_left).id
        self._jr = mj_model.joint(names.wheel_right_joint).id
        self._jl = mj_model.joint(names.wheel_left_joint).id
        self._free = M._free_joint(mj_model, names)
        # Cached views into MjData: valid for the data's lifetime, written in place.
        d = self.data
        self._sd = d.sensordata
        # memoryviews: item assignment of a Python float is ~40 % cheaper than numpy's
        self._ctrl = memoryview(d.ctrl)
        self._xfrc = memoryview(d.xfrc_applied[self._chassis])
        self._xmat = d.xmat[self._chassis]
        self._configure_actuators(mj_model)
        # the delay the model's own buffers apply (then the loop gives today's input)
        self.input_delay = native_delay(
            mj_model, (self._act_r, self._act_l), self.actuator.spec, self.dt, self.substeps, h
        )
        self._qr = int(mj_model.jnt_qposadr[self._jr])
        self._ql = int(mj_model.jnt_qposadr[self._jl])
        self._half_r = 0.5 * robot.r
        self._r_over_2R = robot.r / (2.0 * robot.R)
        self._extra = []
        self.frame_callback = None  # f(plant), called after reset and after every step (video)
        # A fresh plant is one reset at rest at the origin, as the ideal plant: stepped without
        # a reset it starts from a forward pass with the disturbance's wrench applied. reset()
        # sets the step count, the unwrapped yaw, (d_v, F1_v, d_w, F1_w) at the current time and
        # the raw readings.
        self.reset((0.0, 0.0, 0.0), 0.0, 0.0)

    def _configure_actuators(self, m: mujoco.MjModel) -> None:
        """Make the compiled model's two wheel actuators the :attr:`actuator` (a plant built
        without one adopts the model's motors: their symmetric ctrlrange as the limit).

        torque: the ``motor`` actuators' ctrlrange. dc: the actuators become MuJoCo's native
        ``dcmotor`` (:func:`dcmotor_fields`), ``ctrl`` = the driver's voltage [V]."""
        ids = (self._act_r, self._act_l)
        if self._actuator_given is None:
            if not all(_is_torque_motor(m, a) for a in ids):
                raise ConfigError(
                    "model: the wheel actuators are not torque motors (fixed unit gain, no "
                    "bias, no dynamics, gear 1); give the plant an ActuatorSpec"
                )
            lim = [
                float(m.actuator_ctrlrange[a][1]) if m.actuator_ctrllimited[a] else math.inf
                for a in ids
            ]
            if lim[0] != lim[1] or any(
                m.actuator_ctrlrange[a][0] != -lim[0] for a in ids if m.actuator_ctrllimited[a]
            ):
                raise ConfigError(
                    "model: the wheel motors' ctrlrange must be symmetric and equal on both wheels"
                )
            self.actuator = ActuatorSpec(torque_limit=lim[0]).build()
        configure_wheel_actuators(m, ids, self.actuator.spec)
        lo, hi = self.actuator.torque_range()
        self.torque_limits = ((lo, hi), (lo, hi))  # ((lo, hi) right, (lo, hi) left) [N m] at rest
        # every warning of the simulation except the compiler's and the renderer's
        skip = {"mjWARN_INERTIA", "mjWARN_VGEOMFULL"}
        self._poll_warnings = [i for i, name in enumerate(_WARNINGS) if name not in skip]

    def wheel_angles(self) -> tuple[float, float]:
        """The wheel joints' angles [rad] (``qpos``; positive rolls forward), for encoders."""
        q = self.data.qpos
        return float(q[self._qr]), float(q[self._ql])

    @classmethod
    def from_scenario(cls, scenario, **options) -> MujocoPlant:
        """Build the scene for ``scenario`` (robot spec, arena, path markers) and the plant."""
        from wmr.plants.scene import scene_for

        unknown = set(options) - {"velocity_source", "arena"}
        if unknown:
            raise ConfigError(
                f"plant: unknown MuJoCo option(s) {', '.join(sorted(unknown))}; "
                "valid: velocity_source, arena"
            )
        mj_model = scene_for(scenario, arena=options.get("arena"))
        plant = cls(
            mj_model,
            scenario.control_dt,
            scenario.disturbances,
            velocity_source=options.get("velocity_source", scenario.mujoco.velocity_source),
            events=scenario.events,
            actuator=scenario.actuator,
        )
        return plant.built_for(scenario)

    # -- Plant interface ------------------------------------------------------------------------

    def reset(self, pose, v, omega) -> None:
        m, d = self.model, self.data
        x, y, th = (float(p) for p in pose)
        # the mass the events added (also when the compiled loop, wmr.kernel, applied them)
        if self.payload or m.body_mass[self._chassis] != self._chassis_mass0:
            m.body_mass[self._chassis] = self._chassis_mass0
            mujoco.mj_setConst(m, d)
        self._reset_events()
        mujoco.mj_resetData(m, d)
        d.qpos[:] = M.initial_qpos(m, x, y, th)
        dof = m.jnt_dofadr[self._free]
        d.qvel[dof : dof + 6] = (v * math.cos(th), v * math.sin(th), 0.0, 0.0, 0.0, omega)
        R, r = self.robot.R, self.robot.r
        d.qvel[m.jnt_dofadr[self._jr]] = (v + omega * R) / r  # right wheel is the outer one
        d.qvel[m.jnt_dofadr[self._jl]] = (v - omega * R) / r  # when turning left (omega > 0)
        self._k = 0
        self.t = 0.0
        self.data.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)  # first: the wrench below is written along the body axes
        # the disturbance's value and antiderivative at t = 0 start the chain of step means
        self._at_t = self._first_integrals(0.0)
        self._apply_disturbance(0.0)
        # theta is unwrapped from here on: start it at the requested (unwrapped) heading.
        self._yaw_raw = th
        self.theta = th
        self._measure()
        if self.frame_callback is not None:
            self.frame_callback(self)

    def _add_mass(self, mass: float) -> None:
        # A point mass at the chassis COM (= P for d = 0): the chassis body gets heavier, its
        # rotational inertia about its COM is unchanged. mj_setConst refreshes what MuJoCo
        # derives from body masses (subtree masses, ...), as after any model edit; it also
        # resets qpos to qpos0, so the state is kept and the forward pass redone.
        m, d = self.model, self.data
        m.body_mass[self._chassis] = self._chassis_mass0 + self.payload
        qpos = d.qpos.copy()
        qvel = d.qvel.copy()
        mujoco.mj_setConst(m, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_forward(m, d)

    def step(self, u_r: float, u_l: float) -> None:
        """``u_r, u_l``: the actuator inputs (torque motors: the wheel torques [N m]; DC
        motors: the driver's voltages [V])."""
        if self._next_event != -1:
            self._due_events(self._k)
        m, d = self.model, self.data
        if not (u_r * u_r <= _U2 and u_l * u_l <= _U2):
            # MuJoCo would zero such a control (mjWARN_BADCTRL) and carry on: not what was asked
            raise self.diverged(input_cause(u_r, u_l))
        ctrl = self._ctrl
        ctrl[self._act_r] = u_r
        ctrl[self._act_l] = u_l
        # mj_step2 then mj_step1 (together one mj_step): integrate with the forward quantities
        # already computed at the current state, then compute kinematics and sensors at the new
        # state, so that the measurements are of t_{k+1}, not one physics step stale.
        _mj_step2(m, d)
        _mj_step1(m, d)
        if self.substeps > 1:
            k0 = self._k * self.substeps
            for j in range(1, self.substeps):
                if self._disturbed:
                    self._apply_disturbance((k0 + j) * self._h)
                _mj_step2(m, d)
                _mj_step1(m, d)
        self._k += 1
        self.t = self._k * self.dt
        if self._disturbed:
            self._apply_disturbance(self.t)
        self._measure()
        if self.frame_callback is not None:
            self.frame_callback(self)

    def _apply_disturbance(self, t: float) -> None:
        """Write the wrench of the disturbance on the chassis for the physics step starting at
        ``t`` (world frame, at its COM), and record ``d_v(t), d_w(t)``.

        The wrench is the disturbance's exact mean over the step, ``(F1(t + h) - F1(t)) / h``
        from its antiderivative, as the ideal plant integrates it: holding the value at ``t``
        instead would lag a 20 Hz sinusoid by h/2 (a 6 % amplitude difference at 1 ms).
        """
        h = self._h
        nxt = self._first_integrals(t + h)  # (d_v, F1_v, d_w, F1_w) at t + h
        # the values at t, computed by the previous call (or reset)
        self.d_v, f0v, self.d_w, f0w = self._at_t
        self._at_t = nxt
        mean_v = (nxt[1] - f0v) / h
        mean_w = (nxt[3] - f0w) / h
        # Row-major body rotation: heading = column 0, body z = column 2. One read (cheaper
        # than nine scalar numpy accesses), six in-place writes.
        h0, _, z0, h1, _, z1, h2, _, z2 = self._xmat.tolist()
        f = self._xfrc
        f[0] = -mean_v * h0
        f[1] = -mean_v * h1
        f[2] = -mean_v * h2
        f[3] = -mean_w * z0
        f[4] = -mean_w * z1
        f[5] = -mean_w * z2

    def _measure(self) -> None:
        sd = self._sd.tolist()  # one conversion; then plain Python floats
        self._last = sd  # record() reads the raw readings from here
        # one C call picks every reading (cheaper than a dozen indexings)
        x, y, z, qw, qx, qy, qz, wr, wl, vb, wb = self._pick(sd)
        # the envelope first (NaN fails every comparison): speed, yaw rate, tilt, height; a
        # state outside it is never taken as the plant's (the last good one stays readable)
        if not (
            vb * vb <= _V2 and wb * wb <= _W2 and qx * qx + qy * qy <= _TILT_Q2 and z >= _FLOOR_Z
        ):
            raise self.diverged(self._envelope_cause(vb, wb, qx, qy, z))
        self.x = x
        self.y = y
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        self.theta += math.remainder(yaw - self._yaw_raw, 2.0 * math.pi)  # unwrap
        self._yaw_raw = yaw
        self.wheel_speed_r = wr
        self.wheel_speed_l = wl
        if self._use_body:
            self.v = vb
            self.omega = wb
        else:  # wheel-encoder odometry
            self.v = self._half_r * (wr + wl)
            self.omega = self._r_over_2R * (wr - wl)

    def _envelope_cause(self, v, omega, qx, qy, z) -> str:
        if not (
            -SPEED_ENVELOPE <= v <= SPEED_ENVELOPE
            and -YAW_RATE_ENVELOPE <= omega <= YAW_RATE_ENVELOPE
        ):
            return envelope_cause(v, omega)
        if not math.isfinite(qx + qy + z):
            return "non-finite pose"
        if z < self.FLOOR_ENVELOPE_Z:
            return f"P fell through the floor (z = {z:.3g} m)"
        tilt = math.degrees(math.acos(max(-1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
        return f"tipped over (tilt {tilt:.1f} deg > {self.TILT_ENVELOPE_DEG:g} deg)"

    def poll(self) -> None:
        """MuJoCo's warning counters (read every few hundred steps, the loop's chunk: each read
        costs ~0.4 us):
        any warning of the physics (contact or constraint buffers full, bad qacc, ...) ends
        the run as diverged; autoreset is disabled, so none has been papered over."""
        w = self.data.warning
        for i in self._poll_warnings:
            if w[i].number:
                raise self.diverged(
                    f"MuJoCo warning {_WARNINGS[i]} ({w[i].number}x, at or before this time)"
                )

    @property
    def z(self) -> float:
        """Height of P above the world origin [m] (on a ramp: > r)."""
        return self._last[self._i_pos + 2]

    def record(self, k: int, tau_r: float, tau_l: float) -> None:
        wr, wl, vb, wb, vlat, z = self._pick_raw(self._last)  # RAW_SIGNALS, in order
        e0, e1, e2, e3, e4, e5 = self._raw_views
        e0[k] = wr
        e1[k] = wl
        e2[k] = vb
        e3[k] = wb
        e4[k] = vlat
        e5[k] = z

    def bind(self, arrays) -> None:
        super().bind(arrays)
        self._raw_views = self._extra[: len(self.RAW_SIGNALS)]

    def finalize(self, arrays, n: int) -> None:
        wr, wl = arrays["wheel_speed_r"][:n], arrays["wheel_speed_l"][:n]
        arrays["v_enc"][:n] = self._half_r * (wr + wl)
        arrays["omega_enc"][:n] = self._r_over_2R * (wr - wl)
        arrays["slip_v"][:n] = arrays["v_body"][:n] - arrays["v_enc"][:n]
        arrays["slip_w"][:n] = arrays["omega_body"][:n] - arrays["omega_enc"][:n]

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far (name -> count), only those that occurred."""
        return {
            name: int(self.data.warning[i].number)
            for i, name in enumerate(_WARNINGS)
            if self.data.warning[i].number
        }

    def metadata(self) -> dict:
        opt = self.model.opt
        return {
            "plant": self.name,
            "mujoco_version": mujoco.__version__,
            "timestep": float(opt.timestep),
            "substeps": self.substeps,
            "integrator": mujoco.mjtIntegrator(opt.integrator).name,
            "cone": mujoco.mjtCone(opt.cone).name,
            "impratio": float(opt.impratio),
            "velocity_source": self.velocity_source,
            "mujoco_warnings": self.warnings(),
        }
