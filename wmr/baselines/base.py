"""What every baseline shares: the channel error states of the paper, the trajectory-mode
kinematic layer, the wheel mapping and the recorded signals.

Per control step, as the paper's controller (:mod:`wmr.control.paper_controller`):

1. the velocity reference: velocity mode, ``v_d, omega_d`` and their rates from the
   measurement; trajectory mode, the commands of the kinematic LQR
   (:mod:`wmr.baselines.kinematic`) and their backward differences;
2. per channel ``e' = v - v_d`` and ``e = integral(e')`` (trapezoidal rule over the samples:
   exact for the ideal plant's piecewise-linear ``e'``);
3. the baseline's law gives the channel forces ``(tau_v [N], tau_w [N m])`` of the channel
   model ``m e'' = tau - delta``, ``delta = d + m v_d'``;
4. the wheel torques ``tau_{r,l} = (r/2) (tau_v +- tau_w / R)`` [N m].

A subclass sets ``name``, ``Params`` (a frozen :class:`~wmr.baselines._params.KinematicWeights`
subclass read from ``[controller.params]``) and ``extra_signals``, designs its gains in
:meth:`ChannelBaseline.design` and returns its per-step law from :meth:`ChannelBaseline.build`.
"""

from __future__ import annotations

from wmr.api import Controller, Measurement
from wmr.baselines._params import KinematicWeights
from wmr.control.plugins import thaw
from wmr.errors import ConfigError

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
)


def params_of(kind: str, params_type, table) -> KinematicWeights:
    """``[controller.params]`` (a frozen table or a dict) as ``params_type``; its lists come
    back as lists (messages quote them as the file wrote them)."""
    table = thaw(table) if isinstance(table, tuple) else table
    table = {k: list(v) if isinstance(v, tuple) else v for k, v in table.items()}
    return params_type.from_table(kind, table)


class ChannelBaseline(Controller):
    """Base of the baselines, built as ``Cls(scenario=..., robot=...)`` by
    :func:`wmr.control.paper_controller.make_controller` (``robot``: the nominal model)."""

    name = ""
    # velocity mode: the law on the reference; trajectory mode: on the kinematic LQR's command
    modes = ("velocity", "trajectory")
    Params = KinematicWeights
    extra_signals: tuple[str, ...] = ()

    def __init__(self, scenario, robot):
        if scenario.controller.kind != self.name:
            raise ConfigError(
                f"controller.kind: {self.name!r} built for a scenario of kind "
                f"{scenario.controller.kind!r}"
            )
        self.params = params_of(self.name, self.Params, scenario.controller.params)
        self.scenario = scenario
        self.robot = robot
        self.mode = scenario.mode
        self.dt = scenario.control_dt
        self.signals = SIGNALS + self.extra_signals
        self.kinematic = None
        if self.mode == "trajectory":
            from wmr.baselines.kinematic import KinematicLQR

            self.kinematic = KinematicLQR(
                self.params.q_pose, self.params.r_twist, self.dt, self.params.schedule
            )
        self._arrays = None
        self.design()

    def design(self) -> None:
        """Compute the gains from ``self.params``, ``self.robot`` and ``self.dt``."""

    def build(self, m: Measurement):
        """``(law, record_extra)``: ``law(m, e_v, de_v, e_w, de_w, rate_v, rate_w) -> (tau_v,
        tau_w)`` for this run, and ``record_extra(views, j)`` writing :attr:`extra_signals`
        (or None)."""
        raise NotImplementedError

    def bind(self, arrays: dict) -> None:
        self._arrays = [memoryview(arrays[name]) for name in self.signals]

    def metadata(self) -> dict:
        out = {"name": self.name}
        if self.kinematic is not None and self.kinematic.gain is not None:
            out["kinematic_gain"] = self.kinematic.gain.tolist()  # the last one in use
            out["kinematic_designs"] = self.kinematic.designs
        return out

    def reset(self, m: Measurement) -> None:
        if m.mode != self.mode or abs(m.dt - self.dt) > 1e-12 * self.dt:
            raise ConfigError(
                f"controller: the {self.name} controller was built for a {self.mode} "
                f"scenario at control_dt = {self.dt} s, not for this {m.mode} run at {m.dt} s"
            )
        law, record_extra = self.build(m)
        dt = self.dt
        half_dt = 0.5 * dt
        inv_dt = 1.0 / dt
        half_r = 0.5 * self.robot.r
        inv_R = 1.0 / self.robot.R
        kin = self.kinematic.design(m.v_r, m.omega_r) if self.kinematic is not None else None
        traj = kin is not None
        e_v = e_w = de_v = de_w = de_v_prev = de_w_prev = 0.0
        v_d = w_d = vd_prev = wd_prev = rate_v = rate_w = tau_v = tau_w = 0.0
        first = True

        def compute(m: Measurement):
            nonlocal e_v, e_w, de_v, de_w, de_v_prev, de_w_prev, first
            nonlocal v_d, w_d, vd_prev, wd_prev, rate_v, rate_w, tau_v, tau_w
            if traj:
                v_d, w_d = kin(m.x_e, m.y_e, m.theta_e, m.v_r, m.omega_r)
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
                first = False
            else:
                e_v += half_dt * (de_v_prev + de_v)
                e_w += half_dt * (de_w_prev + de_w)
            de_v_prev = de_v
            de_w_prev = de_w
            tau_v, tau_w = law(m, e_v, de_v, e_w, de_w, rate_v, rate_w)
            return half_r * (tau_v + tau_w * inv_R), half_r * (tau_v - tau_w * inv_R)

        arrays = self._arrays
        if arrays is not None:
            (a_vr, a_wr, a_rv, a_rw, a_ev, a_dev, a_ew, a_dew, a_tv, a_tw) = arrays[:10]
            extra = arrays[10:]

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
                if record_extra is not None:
                    record_extra(extra, j)
        else:

            def record(j: int) -> None:
                pass

        self.compute = compute
        self.record = record

    def compute(self, m: Measurement):  # replaced by reset(); the loop always resets first
        raise RuntimeError(f"{type(self).__name__}.compute before reset()")
