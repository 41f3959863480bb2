"""The paper's controller as a :class:`wmr.api.Controller`: eq. 22 with its disturbance
observer per channel and, in trajectory mode, the kinematic tracking law of eqs. 34-35.

Per control step, from the measurement only (docs/design.md, "The velocity loop and its observer"
and "Trajectory tracking"):

1. velocity mode: the reference ``v_d, omega_d``; trajectory mode: the law's commands from
   the pose error of eq. 32 (``v_d'`` is their backward difference: the rate the sampled
   loop experiences);
2. ``e' = v - v_d`` and ``e = integral(e')`` per channel (trapezoidal rule over the samples);
3. the observer's ``delta_hat`` and eq. 22, ``tau = delta_hat - (kp e + kd e')``, per channel,
   mapped to the wheels: ``tau_{r,l} = (r/2) (tau_v +- tau_w / R)``;
4. the observers advance over the step just taken with the torque held over it; this is done
   at the start of the next ``compute`` (fused with the next estimate, ``Observer.step``), so
   ``applied`` has nothing left to do: the torques the actuators applied are also in the
   measurement (``tau_r_applied``, ``tau_l_applied``).

``anti_windup = "none"`` is eq. 22 exactly: the observer is fed the *commanded* torque (the
actuator clips each wheel on its own). ``"conditional"`` and ``"back-calculation"`` are the
saturation-aware variants of :mod:`wmr.control.anti_windup`: the controller fits its wheel torques
into the actuator's range at the measured wheel speeds, feeds the observer the torque applied
and keeps the integral state from winding up; they also record eq. 22's wheel torques before
the limit (``tau_r_demand``, ``tau_l_demand``).

Hot path: ``compute`` and ``record`` are closures over one run's state (plain floats in
closure cells, no attribute lookups), built by :meth:`PaperController.reset`.
"""

from __future__ import annotations

from wmr.api import Controller, Measurement
from wmr.baselines import BASELINES
from wmr.control.laws import make_law
from wmr.control.observers import fused_step, make_observer
from wmr.control.plugins import Registry, thaw
from wmr.scenario.params import CONTROLLER_KINDS, RobotParams, check_anti_windup

SIGNALS = (
    "v_ref",
    "omega_ref",
    "v_ref_rate",
    "omega_ref_rate",
    "e_v",
    "de_v",
    "e_w",
    "de_w",
    "tau_v",
    "tau_w",
    "delta_hat_v",
    "delta_hat_w",
)


class PaperController(Controller):
    """Eq. 22 + observer (+ tracking law) of ``scenario`` for the nominal ``robot``.

    Records :data:`SIGNALS`: the velocity command and its rate [m/s, rad/s, /s], ``e``
    [m, rad], ``e'`` [m/s, rad/s], the channel forces ``tau_v`` [N], ``tau_w`` [N m] and the
    observers' estimates ``delta_hat`` [N, N m].
    """

    name = "paper"
    # velocity mode: eq. 22 on the reference; trajectory mode: on the tracking law's command
    modes = ("velocity", "trajectory")
    signals = SIGNALS

    def __init__(self, scenario, robot: RobotParams):
        check_anti_windup(scenario.controller, scenario.observer.kind)
        self.aware = scenario.controller.aware
        if self.aware:
            from wmr.control.anti_windup import DEMAND_SIGNALS

            self.signals = SIGNALS + DEMAND_SIGNALS
        self.scenario = scenario
        self.robot = robot
        self.mode = scenario.mode
        self.dt = scenario.control_dt
        path = scenario.plugin_path
        self.observers = (
            make_observer(scenario.observer, 0, robot.m_v, self.dt, path),
            make_observer(scenario.observer, 1, robot.m_w, self.dt, path),
        )
        self.law = make_law(scenario.tracking, path) if self.mode == "trajectory" else None
        self._arrays = None
        self.reset_count = 0

    def bind(self, arrays: dict) -> None:
        self._arrays = [memoryview(arrays[name]) for name in self.signals]

    def metadata(self) -> dict:
        sc = self.scenario
        out = {
            "name": self.name,
            "observer": sc.observer.kind,
            "anti_windup": sc.controller.anti_windup,
        }
        if self.aware:
            out["allocation"] = sc.controller.allocation
        if self.mode == "trajectory":
            out["law"] = sc.tracking.law
        return out

    def reset(self, m: Measurement) -> None:
        """Restart every state (observers, ``e``, the law's previous command) and build this
        run's ``compute`` / ``applied`` / ``record``."""
        if m.mode != self.mode or abs(m.dt - self.dt) > 1e-12 * self.dt:
            from wmr.errors import ConfigError

            raise ConfigError(
                f"controller: the paper controller was built for a {self.mode} "
                f"scenario at control_dt = {self.dt} s, not for this {m.mode} "
                f"run at {m.dt} s (wmr.control.paper_controller.make_controller)"
            )
        self.reset_count += 1
        if self.aware:
            from wmr.control import anti_windup

            self.compute, self.record = anti_windup.build(self, m, self._arrays)
            return
        sc, robot = self.scenario, self.robot
        dt = self.dt
        half_dt = 0.5 * dt
        inv_dt = 1.0 / dt
        kp_v, kp_w = sc.gains.kp
        kd_v, kd_w = sc.gains.kd
        half_r = 0.5 * robot.r
        inv_R = 1.0 / robot.R
        obs_v, obs_w = self.observers
        est_v, step_v = obs_v.estimate, fused_step(obs_v)
        est_w, step_w = obs_w.estimate, fused_step(obs_w)
        law = self.law
        traj = law is not None
        # the run's state, in closure cells
        e_v = e_w = 0.0
        de_v = de_w = de_v_prev = de_w_prev = 0.0
        vd_prev = wd_prev = 0.0
        v_d = w_d = rate_v = rate_w = tau_v = tau_w = dh_v = dh_w = 0.0
        first = True

        def compute(m: Measurement):
            nonlocal e_v, e_w, de_v, de_w, de_v_prev, de_w_prev, vd_prev, wd_prev, first
            nonlocal v_d, w_d, rate_v, rate_w, tau_v, tau_w, dh_v, dh_w
            if traj:
                v_d, w_d = law(m.x_e, m.y_e, m.theta_e, m.v_r, m.omega_r)
                if first:
                    vd_prev, wd_prev = v_d, w_d
                rate_v = (v_d - vd_prev) * inv_dt
                rate_w = (w_d - wd_prev) * inv_dt
                vd_prev, wd_prev = v_d, w_d
            else:
                v_d = m.v_ref
                w_d = m.omega_ref
                rate_v = m.v_ref_rate
                rate_w = m.omega_ref_rate
            de_v = m.v - v_d
            de_w = m.omega - w_d
            if first:
                obs_v.reset(de_v)
                obs_w.reset(de_w)
                first = False
                dh_v = est_v(de_v)
                dh_w = est_w(de_w)
            else:
                e_v += half_dt * (de_v_prev + de_v)
                e_w += half_dt * (de_w_prev + de_w)
                # the previous step's update (its torque and e'), then this step's estimate
                dh_v = step_v(tau_v, de_v_prev, de_v)
                dh_w = step_w(tau_w, de_w_prev, de_w)
            de_v_prev = de_v
            de_w_prev = de_w
            tau_v = dh_v - (kp_v * e_v + kd_v * de_v)  # eq. 22
            tau_w = dh_w - (kp_w * e_w + kd_w * de_w)
            return half_r * (tau_v + tau_w * inv_R), half_r * (tau_v - tau_w * inv_R)

        arrays = self._arrays
        if arrays is not None:
            (a_vr, a_wr, a_rv, a_rw, a_ev, a_dev, a_ew, a_dew, a_tv, a_tw, a_dhv, a_dhw) = arrays

            def record(j: int) -> None:
                a_vr[j] = v_d
                a_wr[j] = w_d
                a_rv[j] = rate_v
                a_rw[j] = rate_w
                a_ev[j] = e_v
                a_dev[j] = de_v
                a_ew[j] = e_w
                a_dew[j] = de_w
                a_tv[j] = tau_v
                a_tw[j] = tau_w
                a_dhv[j] = dh_v
                a_dhw[j] = dh_w
        else:

            def record(j: int) -> None:
                pass

        self.compute = compute
        self.record = record

    def compute(self, m: Measurement):  # replaced by reset(); the loop always resets first
        raise RuntimeError("PaperController.compute before reset()")


#: Controllers by ``controller.kind``: the paper's and the baselines of :mod:`wmr.baselines`
#: (built from the scenario and the nominal robot) and ``"package.module:ClassName"``
#: plug-ins (built from ``[controller.params]``).
CONTROLLERS = Registry("controller.kind", {"reset": 1, "compute": 1, "applied": 2})
CONTROLLERS.register("paper", PaperController)
for _kind, _cls in BASELINES.items():
    CONTROLLERS.register(_kind, _cls)
assert CONTROLLERS.names == CONTROLLER_KINDS


def make_controller(scenario, robot: RobotParams) -> Controller:
    """The controller ``scenario.controller.kind`` for the nominal ``robot``."""
    kind = scenario.controller.kind
    kwargs = (
        {"scenario": scenario, "robot": robot}
        if kind in CONTROLLERS.names
        else thaw(scenario.controller.params)
    )
    return CONTROLLERS.build(kind, kwargs, scenario.plugin_path)
