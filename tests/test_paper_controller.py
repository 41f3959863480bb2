"""The paper's controller (:mod:`wmr.control.paper_controller`) driven step by step, without a
plant.

The controller is fed hand-made measurements and its torques and recorded signals are checked
against eq. 22 in closed form (docs/design.md "The velocity loop and its observer"): ``e' = v -
v_d``, ``e`` the trapezoidal
integral of ``e'``, ``tau = delta_hat - (kp e + kd e')`` per channel, ``tau_{r,l} = (r/2) (tau_v
+- tau_w / R)``, the observer's estimate at step k+1 from the channel force held over step k.

The robot, gains and control period are dyadic (powers of two and small multiples), so the
arithmetic of these closed forms is exact in binary floating point: most checks are ``==``.
"""

from __future__ import annotations

import math
import textwrap
import uuid
from dataclasses import replace

import numpy as np
import pytest

from wmr import loop
from wmr.actuators import ActuatorSpec
from wmr.api import Measurement
from wmr.control.laws import kanayama_law, paper_law
from wmr.control.paper_controller import CONTROLLERS, SIGNALS, PaperController, make_controller
from wmr.errors import ConfigError, PluginError
from wmr.scenario import presets
from wmr.scenario.params import ControllerParams, Gains, ObserverParams, RobotParams, TrackingParams

ROBOT = RobotParams(m_v=8.0, m_w=4.0, r=0.0625, R=0.25)  # dyadic: exact arithmetic below
DT = 1.0 / 1024.0  # [s]
KP = (32.0, 16.0)
KD = (4.0, 2.0)
GAMMA = (8.0, 16.0)  # [rad/s] the DOB's, per channel (different: a swapped channel shows)
NO_LIMIT = ActuatorSpec()  # an unlimited torque source


def scenario(
    mode: str = "velocity",
    observer: str = "none",
    anti_windup: str = "none",
    allocation: str = "scale",
    actuator: ActuatorSpec = NO_LIMIT,
    tracking: TrackingParams | None = None,
    gains: Gains | None = None,
    plugin_path: tuple = (),
    kind: str = "paper",
    params: tuple | dict = (),
):
    base = presets.get("paper-velocity" if mode == "velocity" else "paper-circle")
    return replace(
        base,
        duration=0.25,
        control_dt=DT,
        gains=(gains or Gains(KP, KD)) if kind == "paper" else None,  # the paper's own
        observer=ObserverParams(kind=observer, gamma=GAMMA),
        tracking=tracking or base.tracking,
        controller=ControllerParams(
            kind=kind, params=params, anti_windup=anti_windup, allocation=allocation
        ),
        actuator=actuator,
        plugin_path=plugin_path,
    )


class Driver:
    """One controller fed measurements by hand, its signals bound to arrays of ``n`` samples.

    ``step(**fields)`` sets the measurement's fields (the rest keep their values, as the loop
    updates one Measurement in place), resets the controller at step 0, computes, records at
    index k and sets ``tau_*_applied`` to ``apply(command)`` (default: applied as commanded)."""

    def __init__(self, sc, n: int = 16, actuator=None, apply=None, robot=ROBOT):
        self.ctl = make_controller(sc, robot)
        self.arrays = {s: np.full(n, np.nan) for s in self.ctl.signals}
        self.ctl.bind(self.arrays)
        self.m = Measurement(dt=sc.control_dt, robot=robot, mode=sc.mode, actuator=actuator)
        self.apply = apply or (lambda t_r, t_l, m: (t_r, t_l))
        self.k = 0
        self.out = []

    def step(self, **fields):
        m = self.m
        for name, value in fields.items():
            setattr(m, name, value)
        m.step = self.k
        m.t = self.k * m.dt
        if self.k == 0:
            self.ctl.reset(m)
        cmd = self.ctl.compute(m)
        self.ctl.record(self.k)
        self.out.append(cmd)
        m.tau_r_applied, m.tau_l_applied = self.apply(cmd[0], cmd[1], m)
        self.k += 1
        return cmd

    def __getitem__(self, name):
        return self.arrays[name][: self.k]


def velocity_rows(n: int = 6):
    """Measured velocities around a constant command (v_d, omega_d) = (2, 1): dyadic steps."""
    vs = [2.5, 2.25, 1.75, 2.0, 3.0, 2.625, 1.5, 2.125][:n]
    ws = [1.75, 0.5, 1.25, 1.0, 0.25, 1.5, 0.75, 1.125][:n]
    return [
        dict(v=v, omega=w, v_d=2.0, omega_d=1.0, v_d_rate=0.5, omega_d_rate=-0.25)
        for v, w in zip(vs, ws, strict=True)
    ]


def wheels(tau_v: float, tau_w: float, robot=ROBOT):
    """``(r/2) (tau_v +- tau_w / R)`` [N m]: the channel forces on the wheels."""
    return 0.5 * robot.r * (tau_v + tau_w / robot.R), 0.5 * robot.r * (tau_v - tau_w / robot.R)


# --- eq. 22 in closed form ----------------------------------------------------------------------


@pytest.mark.parametrize("observer", ["none", "dob", "tde", "eso"])
def test_first_step_is_pd_on_the_velocity_error(observer):
    """At t = 0: e = 0 and every built-in observer starts at delta_hat = 0 (the DOB by xi(0) =
    g m e'(0): no kick), so eq. 22 is -kd e' per channel, mapped to the wheels."""
    d = Driver(scenario(observer=observer))
    t_r, t_l = d.step(v=2.5, omega=1.75, v_d=2.0, omega_d=1.0, v_d_rate=0.0, omega_d_rate=0.0)
    tau_v, tau_w = -KD[0] * 0.5, -KD[1] * 0.75  # -2 N, -1.5 N m
    assert (t_r, t_l) == wheels(tau_v, tau_w) == (-0.25, 0.125)
    assert (d["tau_v"][0], d["tau_w"][0]) == (tau_v, tau_w)
    assert (d["delta_hat_v"][0], d["delta_hat_w"][0]) == (0.0, 0.0)
    assert (d["e_v"][0], d["e_w"][0]) == (0.0, 0.0)
    assert (d["de_v"][0], d["de_w"][0]) == (0.5, 0.75)


def test_integral_is_the_trapezoid_of_the_error_and_eq_22_holds_every_step():
    """Without an observer: e_k = sum over the steps of dt (e'_{i-1} + e'_i) / 2 per channel,
    and tau = -(kp e + kd e'). Dyadic inputs: exact."""
    d = Driver(scenario(observer="none"))
    rows = velocity_rows(8)
    e = [0.0, 0.0]
    prev = None
    for row in rows:
        t_r, t_l = d.step(**row)
        de = (row["v"] - 2.0, row["omega"] - 1.0)
        if prev is not None:
            e = [e[i] + 0.5 * DT * (prev[i] + de[i]) for i in range(2)]
        prev = de
        tau = [-(KP[i] * e[i] + KD[i] * de[i]) for i in range(2)]
        k = d.k - 1
        assert (d["e_v"][k], d["e_w"][k]) == tuple(e)
        assert (d["de_v"][k], d["de_w"][k]) == de
        assert (d["tau_v"][k], d["tau_w"][k]) == tuple(tau)
        assert (t_r, t_l) == wheels(*tau)
    assert e[0] != 0.0 and e[1] != 0.0


def test_tde_estimate_is_the_previous_steps_commanded_force_less_the_inertia_term():
    """Time-delay estimation makes the fused observer step visible: delta_hat_k = tau_{k-1} -
    m (e'_k - e'_{k-1}) / dt with the channel force tau_{k-1} commanded over step k-1. With
    anti_windup = "none" that is the command even when the actuator delivered less (here a
    quarter of it): eq. 22 as it is."""
    d = Driver(scenario(observer="tde"), apply=lambda t_r, t_l, m: (0.25 * t_r, 0.25 * t_l))
    for row in velocity_rows(8):
        d.step(**row)
    tau = {"v": d["tau_v"], "w": d["tau_w"]}
    for ch, mass in (("v", ROBOT.m_v), ("w", ROBOT.m_w)):
        de, dh = d[f"de_{ch}"], d[f"delta_hat_{ch}"]
        assert dh[0] == 0.0
        want = tau[ch][:-1] - mass * (de[1:] - de[:-1]) / DT
        assert np.array_equal(dh[1:], want), ch
        assert np.all(want != 0.0)


def test_dob_estimate_is_the_zoh_low_pass_of_the_step_mean_disturbance():
    """The DOB's identity (wmr.control.observers): delta_hat_{k+1} = a delta_hat_k + (1 - a) dbar_k,
    dbar_k = tau_k - m (e'_{k+1} - e'_k) / dt, a = exp(-gamma dt), per channel with its own
    gamma and inertia."""
    d = Driver(scenario(observer="dob"))
    for row in velocity_rows(8):
        d.step(**row)
    for i, ch in enumerate(("v", "w")):
        a = math.exp(-GAMMA[i] * DT)
        de, dh, tau = d[f"de_{ch}"], d[f"delta_hat_{ch}"], d[f"tau_{ch}"]
        dbar = tau[:-1] - ROBOT.inertia[i] * (de[1:] - de[:-1]) / DT
        want = a * dh[:-1] + (1.0 - a) * dbar
        # terms of ~1e3 N (m e' / dt) cancel to ~1e1: 1e-9 absolute is ~1e5 ulps of them
        assert np.max(np.abs(dh[1:] - want)) < 1e-9, ch
        assert np.min(np.abs(dh[1:])) > 0.01
        tau_law = dh - (KP[i] * d[f"e_{ch}"] + KD[i] * de)
        assert np.array_equal(tau, tau_law)  # eq. 22 with the estimate, exactly


def test_velocity_mode_records_the_reference_and_its_rate_as_measured():
    d = Driver(scenario())
    rows = velocity_rows(3)
    for j, row in enumerate(rows):
        d.step(
            **{
                **row,
                "v_ref": 2.0 + j,
                "omega_ref": 1.0 - j,
                "v_ref_rate": 0.5 * j,
                "omega_ref_rate": -j,
            }
        )
    assert list(d["v_ref"]) == [2.0, 3.0, 4.0]
    assert list(d["omega_ref"]) == [1.0, 0.0, -1.0]
    assert list(d["v_ref_rate"]) == [0.0, 0.5, 1.0]
    assert list(d["omega_ref_rate"]) == [0.0, -1.0, -2.0]
    assert list(d["de_v"]) == [r["v"] - (2.0 + j) for j, r in enumerate(rows)]
    assert list(d["de_w"]) == [r["omega"] - (1.0 - j) for j, r in enumerate(rows)]


POSES = [(0.5, -0.25, 0.125), (0.25, 0.5, -0.375), (-0.125, 0.25, 0.0), (0.75, 0.0, 0.25)]


@pytest.mark.parametrize("anti_windup", ["none", "conditional", "back-calculation"])
@pytest.mark.parametrize("law", ["paper", "kanayama"])
def test_trajectory_mode_commands_are_the_laws_and_their_rate_a_backward_difference(
    law, anti_windup
):
    """Trajectory mode: (v_d, omega_d) is the law of the pose error of eq. 32 and the reference
    speeds v_r, omega_r; its rate the backward difference (0 at the first sample); e' = v -
    v_d. The same in the saturation-aware variants (here never limited)."""
    rho = (1.5, 2.0, 0.75)
    fn = paper_law if law == "paper" else kanayama_law
    sc = scenario("trajectory", "dob", anti_windup, tracking=TrackingParams(rho=rho, law=law))
    d = Driver(sc)
    v_r, w_r = 2.0, 1.0
    want_v, want_w = [], []
    for j, (x_e, y_e, th_e) in enumerate(POSES):
        d.step(x_e=x_e, y_e=y_e, theta_e=th_e, v_r=v_r, omega_r=w_r, v=1.5 + 0.25 * j, omega=0.5)
        v_c, w_c = fn(x_e, y_e, th_e, v_r, w_r, *rho)
        want_v.append(v_c)
        want_w.append(w_c)
    assert list(d["v_ref"]) == want_v and list(d["omega_ref"]) == want_w
    assert list(d["v_ref_rate"]) == [0.0, *(np.diff(want_v) / DT)]
    assert list(d["omega_ref_rate"]) == [0.0, *(np.diff(want_w) / DT)]
    assert list(d["de_v"]) == [1.5 + 0.25 * j - v for j, v in enumerate(want_v)]
    assert list(d["de_w"]) == [0.5 - w for w in want_w]
    assert len(set(want_v)) == len(POSES) and len(set(want_w)) == len(POSES)


def fresh_module(tmp_path, stem: str, source: str) -> str:
    """Write ``source`` as a module of a new name in ``tmp_path``: never imported before in this
    process, so only the scenario's plugin_path can find it."""
    name = f"{stem}_{uuid.uuid4().hex}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(source))
    return name


def test_a_plugin_tracking_law_is_built_from_its_params_and_called_each_step(tmp_path):
    mod = fresh_module(
        tmp_path,
        "pc_law",
        """
        from wmr.api import TrackingLaw

        class Law(TrackingLaw):
            def __init__(self, k, bias):
                self.k, self.bias = k, bias

            def __call__(self, x_e, y_e, th_e, v_r, w_r):
                return v_r + self.k * x_e, w_r + self.k * y_e + self.bias
        """,
    )
    sc = scenario(
        "trajectory",
        tracking=TrackingParams(law=f"{mod}:Law", params={"k": 2.0, "bias": 0.5}),
        plugin_path=(str(tmp_path),),
    )
    d = Driver(sc)
    for x_e, y_e, th_e in POSES[:3]:
        d.step(x_e=x_e, y_e=y_e, theta_e=th_e, v_r=2.0, omega_r=1.0, v=2.0, omega=1.0)
    assert list(d["v_ref"]) == [2.0 + 2.0 * p[0] for p in POSES[:3]]
    assert list(d["omega_ref"]) == [1.5 + 2.0 * p[1] for p in POSES[:3]]
    assert d.ctl.metadata()["law"] == f"{mod}:Law"


def test_a_plugin_observer_serves_both_channels_with_their_inertia(tmp_path):
    """A plug-in observer (here delta_hat = c m e', found on plugin_path) is built per channel
    with that channel's inertia, and its estimate enters eq. 22."""
    mod = fresh_module(
        tmp_path,
        "pc_obs",
        """
        from wmr.api import Observer

        class Obs(Observer):
            def __init__(self, m, dt, c):
                super().__init__(m, dt)
                self.c = c
            def reset(self, de0):
                pass
            def estimate(self, de):
                return self.c * self.m * de
            def update(self, tau, de):
                pass
        """,
    )
    sc = replace(
        scenario(plugin_path=(str(tmp_path),)),
        observer=ObserverParams(kind=f"{mod}:Obs", params={"c": 0.5}),
    )
    d = Driver(sc)
    for row in velocity_rows(2):
        d.step(**row)
    assert list(d["delta_hat_v"]) == [0.5 * ROBOT.m_v * de for de in d["de_v"]]
    assert list(d["delta_hat_w"]) == [0.5 * ROBOT.m_w * de for de in d["de_w"]]
    assert d["tau_v"][0] == 0.5 * ROBOT.m_v * 0.5 - KD[0] * 0.5
    with pytest.raises(ConfigError, match=r"^controller.anti_windup: .*plug-in observer"):
        PaperController(replace(sc, controller=ControllerParams(anti_windup="conditional")), ROBOT)


def test_record_writes_each_signal_at_its_index_and_nothing_without_bound_arrays():
    d = Driver(scenario(observer="dob"), n=6)
    rows = [{**r, "v_ref_rate": 0.125, "omega_ref_rate": -0.375} for r in velocity_rows(3)]
    for row in rows:
        d.step(**row)
    arrays = d.arrays
    assert all(np.all(np.isnan(arrays[s][3:])) for s in SIGNALS)  # only indices 0..2 written
    d.ctl.record(5)  # the state of the last compute, at another index
    assert all(arrays[s][5] == arrays[s][2] for s in SIGNALS)
    values = {s: arrays[s][2] for s in SIGNALS}
    assert len(set(values.values())) == len(SIGNALS)  # all different: a swapped array shows
    assert values["e_v"] == d["e_v"][2] and values["tau_w"] == d["tau_w"][2]
    # unbound: computes the same torques and records nothing, without an error
    ctl = make_controller(scenario(observer="dob"), ROBOT)
    m = Measurement(dt=DT, robot=ROBOT, mode="velocity")
    out = []
    for k, row in enumerate(rows):
        for name, value in row.items():
            setattr(m, name, value)
        if k == 0:
            ctl.reset(m)
        out.append(ctl.compute(m))
        ctl.record(k)
        m.tau_r_applied, m.tau_l_applied = out[-1]
    assert out == d.out


def test_signals_are_the_documented_names():
    assert SIGNALS == (
        "v_ref", "omega_ref", "v_ref_rate", "omega_ref_rate", "e_v", "de_v", "e_w", "de_w",
        "tau_v", "tau_w", "delta_hat_v", "delta_hat_w",
    )  # fmt: skip
    assert make_controller(scenario(), ROBOT).signals == SIGNALS
    aware = make_controller(scenario(anti_windup="conditional"), ROBOT)
    assert aware.signals == SIGNALS + ("tau_r_demand", "tau_l_demand")
    tr = loop.run(scenario(observer="dob").with_duration(0.01), "ideal")
    assert set(SIGNALS) <= set(tr.names)


def test_metadata_names_the_controller_its_observer_and_what_the_mode_adds():
    assert make_controller(scenario(observer="tde"), ROBOT).metadata() == {
        "name": "paper",
        "observer": "tde",
        "anti_windup": "none",
    }
    sc = scenario("trajectory", "dob", "back-calculation", "per-wheel")
    assert make_controller(sc, ROBOT).metadata() == {
        "name": "paper",
        "observer": "dob",
        "anti_windup": "back-calculation",
        "allocation": "per-wheel",
        "law": "paper",
    }


def test_reset_refuses_another_mode_or_control_period():
    # 1e-12 relative exactly (2^-50 s on this period, exact in binary) is still the same period
    dt0 = 2.0**-50 / 1e-12
    edge = make_controller(replace(scenario(), control_dt=dt0), ROBOT)
    edge.reset(Measurement(dt=dt0 + 2.0**-50, robot=ROBOT, mode="velocity"))
    assert edge.reset_count == 1
    ctl = make_controller(scenario(), ROBOT)
    for mode, dt in (("trajectory", DT), ("velocity", 2 * DT), ("velocity", DT * (1 + 1e-11))):
        m = Measurement(dt=dt, robot=ROBOT, mode=mode)
        with pytest.raises(ConfigError) as info:
            ctl.reset(m)
        assert str(info.value) == (
            f"controller: the paper controller was built for a velocity scenario at "
            f"control_dt = {DT} s, not for this {mode} run at {dt} s "
            f"(wmr.control.paper_controller.make_controller)"
        )
    assert ctl.reset_count == 0
    # a rounding-level difference (1e-13 relative, under the 1e-12 tolerance) is the same period
    for dt in (DT, DT * (1 + 1e-13), DT * (1 - 1e-13)):
        ctl.reset(Measurement(dt=dt, robot=ROBOT, mode="velocity"))
    assert ctl.reset_count == 3


def test_compute_before_reset_is_an_error():
    ctl = PaperController(scenario(), ROBOT)
    with pytest.raises(RuntimeError, match=r"^PaperController.compute before reset\(\)$"):
        ctl.compute(Measurement(dt=DT, robot=ROBOT, mode="velocity"))


@pytest.mark.parametrize("anti_windup", ["none", "back-calculation"])
def test_reset_restarts_every_state_reruns_are_bit_identical(anti_windup):
    """A second run after reset (the integral, the observers, the law's previous command all
    restarted) gives the first run's torques and signals bit for bit."""
    sc = scenario("trajectory", "dob", anti_windup, actuator=ActuatorSpec(torque_limit=0.5))
    d = Driver(sc, n=8)
    rows = [
        dict(x_e=x, y_e=y, theta_e=t, v_r=2.0, omega_r=1.0, v=1.0, omega=0.25) for x, y, t in POSES
    ]
    for row in rows:
        d.step(**row)
    first = {s: d[s].copy() for s in d.ctl.signals}
    out, d.out, d.k = d.out, [], 0
    d.m.tau_r_applied = d.m.tau_l_applied = 0.0
    for row in rows:
        d.step(**row)
    assert d.out == out
    assert all(np.array_equal(d[s], first[s]) for s in d.ctl.signals)
    assert d.ctl.reset_count == 2
    assert first["e_v"][0] == 0.0 and first["e_v"][-1] != 0.0


# --- the registry of controllers ----------------------------------------------------------------


def test_the_registry_builds_the_paper_controller_from_the_scenario_and_robot():
    assert CONTROLLERS.names[0] == "paper"  # the baselines (wmr.baselines) follow it
    assert CONTROLLERS.field == "controller.kind"
    ctl = make_controller(scenario(observer="dob"), ROBOT)
    assert type(ctl) is PaperController and ctl.robot is ROBOT
    assert [o.m for o in ctl.observers] == [ROBOT.m_v, ROBOT.m_w]
    assert [o.gamma for o in ctl.observers] == list(GAMMA)
    assert ctl.law is None
    assert make_controller(scenario("trajectory"), ROBOT).law is not None


PLUGIN = """
from wmr.api import Controller

class Ctl(Controller):
    def __init__(self, gain, bias=0.0):
        self.gain, self.bias = gain, bias
    def reset(self, m):
        pass
    def compute(self, m):
        return self.gain * (m.v_ref - m.v) + self.bias, self.gain * (m.omega_ref - m.omega)

class NoApplied:
    def reset(self, m):
        pass
    def compute(self, m):
        return 0.0, 0.0

class OneArgApplied(NoApplied):
    def applied(self, tau):
        pass

class TwoArgReset(Controller):
    def reset(self, m, extra):
        pass
    def compute(self, m):
        return 0.0, 0.0

class TwoArgCompute(Controller):
    def compute(self, m, extra):
        return 0.0, 0.0
"""


def test_a_plugin_controller_is_built_from_its_params_and_checked_for_the_protocol(tmp_path):
    mod = fresh_module(tmp_path, "pc_ctl", PLUGIN)
    path = (str(tmp_path),)
    ctl = make_controller(
        scenario(kind=f"{mod}:Ctl", params={"gain": 2.0, "bias": 0.25}, plugin_path=path),
        ROBOT,
    )
    m = Measurement(dt=DT, robot=ROBOT, mode="velocity")
    m.v, m.v_ref, m.omega, m.omega_ref = 1.5, 2.0, 1.25, 1.0
    ctl.reset(m)
    assert ctl.compute(m) == (1.25, -0.5)
    assert type(ctl).__name__ == "Ctl" and (ctl.gain, ctl.bias) == (2.0, 0.25)  # built as is
    for name, method in (
        ("NoApplied", "applied"),
        ("OneArgApplied", "applied"),
        ("TwoArgReset", "reset"),
        ("TwoArgCompute", "compute"),
    ):
        with pytest.raises(PluginError, match=rf"^controller.kind: .*{method}"):
            make_controller(scenario(kind=f"{mod}:{name}", plugin_path=path), ROBOT)
    with pytest.raises(PluginError, match=rf"^controller.kind: '{mod}:Ctl' rejects its params"):
        make_controller(scenario(kind=f"{mod}:Ctl", params={"gains": 2.0}, plugin_path=path), ROBOT)
