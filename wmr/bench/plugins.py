"""``wmr bench --only plugins``: what a plug-in costs per control step, beside the built-in
path, on both plants, all measured in the same run (interleaved, best of N).

* ``zero``: a controller that returns (0, 0): the loop and the plant alone (the floor);
* ``paper``: the built-in :class:`wmr.control.paper_controller.PaperController`, the default
  path: the compiled loop (docs/compiled-loop.md), on both plants;
* ``paper_python``: the same on the Python loop (``loop.run(..., compiled=False)``), the path
  the plug-ins take, so that its difference to ``zero`` is the controller's own cost;
* ``wheel_pd``: a plug-in :class:`wmr.api.Controller` written in plain Python, a PD on the
  wheel speeds (the kind of class a user writes first);
* ``paper_plugin_dob``: the paper's controller with :class:`PluginDOB`, the paper's DOB written
  as a plug-in observer (``observer.kind = "wmr.bench.plugins:PluginDOB"``, built through the
  registry, so wrapped in :class:`wmr.control.plugin_values.Checked`; no fused ``step``), beside
  ``paper_dob_eq22``, the built-in DOB on the same scenario (eq. 22 as written: the
  saturation-aware variants exist for the built-in observers only) on the Python loop: the same
  arithmetic on the same path, so the difference is the plug-in observer alone
  (tests/test_bench.py checks that both give the same run bit for bit).

Reported per plant: microseconds per control step of each, each controller's own cost on the
Python loop (its time minus ``zero``'s), and the compiled loop's speed-up on the built-in
controller (``paper_python`` over ``paper``).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from wmr.api import BatchController, Controller, Observer


class WheelPD(Controller):
    """``tau = kp (w_d - w) - kd w'`` per wheel [N m], w_d from (v_ref, omega_ref) [rad/s]."""

    name = "wheel-pd"

    def __init__(self, kp: float = 0.05, kd: float = 0.0005):
        self.kp, self.kd = kp, kd

    def reset(self, m) -> None:
        self.inv_r = 1.0 / m.robot.r
        self.R = m.robot.R
        self.prev_r = m.wheel_speed_r
        self.prev_l = m.wheel_speed_l

    def compute(self, m):
        wd_r = (m.v_ref + self.R * m.omega_ref) * self.inv_r
        wd_l = (m.v_ref - self.R * m.omega_ref) * self.inv_r
        w_r, w_l = m.wheel_speed_r, m.wheel_speed_l
        k = self.kd / m.dt
        tau_r = self.kp * (wd_r - w_r) - k * (w_r - self.prev_r)
        tau_l = self.kp * (wd_l - w_l) - k * (w_l - self.prev_l)
        self.prev_r, self.prev_l = w_r, w_l
        return tau_r, tau_l

    @classmethod
    def batch(cls, params: list[dict]) -> WheelPDBatch:
        return WheelPDBatch([cls(**p) for p in params])


class WheelPDBatch(BatchController):
    """:class:`WheelPD`'s batch form (examples/wheel_pd.py's conversion): the same lines on
    arrays of N, so a batch of it runs at the batch's speed (``wmr bench --only batch``)."""

    name = "wheel-pd"

    def __init__(self, runs: list[WheelPD]):
        self.kp = np.array([c.kp for c in runs])
        self.kd = np.array([c.kd for c in runs])

    def reset(self, m) -> None:
        self.inv_r = 1.0 / m.robot.r
        self.R = m.robot.R
        self.prev_r = m.wheel_speed_r.copy()
        self.prev_l = m.wheel_speed_l.copy()

    def compute(self, m):
        wd_r = (m.v_ref + self.R * m.omega_ref) * self.inv_r
        wd_l = (m.v_ref - self.R * m.omega_ref) * self.inv_r
        w_r, w_l = m.wheel_speed_r, m.wheel_speed_l
        k = self.kd / m.dt
        tau_r = self.kp * (wd_r - w_r) - k * (w_r - self.prev_r)
        tau_l = self.kp * (wd_l - w_l) - k * (w_l - self.prev_l)
        self.prev_r[:] = w_r
        self.prev_l[:] = w_l
        return tau_r, tau_l


class PluginDOB(Observer):
    """The paper's first-order DOB, ``delta_hat = gamma / (s + gamma) delta`` [N or N m], as a
    user would write it against :mod:`wmr.api` (``update`` then ``estimate``, no fused step):
    the arithmetic of the built-in :class:`wmr.control.observers.FirstOrderDOB`, operation for
    operation, so that its runs are the built-in's bit for bit."""

    def __init__(self, m: float, dt: float, gamma: float):
        super().__init__(m, dt)
        self.a = math.exp(-gamma * self.dt)
        self.one_minus_a = -math.expm1(-gamma * self.dt)
        self.gm = self.one_minus_a / self.dt * self.m
        self.xi = 0.0

    def reset(self, de0: float) -> None:
        self.xi = self.gm * de0

    def estimate(self, de: float) -> float:
        return self.xi - self.gm * de

    def update(self, tau: float, de: float) -> None:
        self.xi = self.a * self.xi + self.one_minus_a * (tau + self.gm * de)


#: The observer section of a scenario that runs :class:`PluginDOB` as a plug-in.
PLUGIN_DOB_KIND = "wmr.bench.plugins:PluginDOB"


def plugin_dob_scenarios(sc):
    """``(builtin, plugin)``: ``sc`` with eq. 22 as written (``anti_windup = "none"``: the
    saturation-aware variants exist for the built-in observers only) and its DOB, and the same
    with the DOB replaced by :class:`PluginDOB` of the same gamma, through the registry."""
    from wmr.scenario.params import ObserverParams

    builtin = replace(sc, controller=replace(sc.controller, anti_windup="none"))
    gamma = sc.observer.gamma
    params = {"gamma": [float(gamma[0]), float(gamma[1])]}
    return builtin, replace(builtin, observer=ObserverParams(kind=PLUGIN_DOB_KIND, params=params))


class Zero(Controller):
    name = "zero"

    def compute(self, m):
        return 0.0, 0.0


def bench_plugins(repeat: int) -> dict:
    from wmr import loop
    from wmr.plants import make_plant
    from wmr.scenario import presets

    sc = presets.get("tuned-velocity").with_duration(10.0)
    builtin, plug = plugin_dob_scenarios(sc)
    out = {}
    for kind in ("ideal", "mujoco"):
        plants = {"a": make_plant(kind, sc), "b": make_plant(kind, plug)}
        cases = {  # name: (scenario, plant, controller factory, the compiled loop allowed)
            "zero": (sc, "a", Zero, True),
            "paper": (sc, "a", lambda: None, True),
            "paper_python": (sc, "a", lambda: None, False),
            "wheel_pd": (sc, "a", WheelPD, True),
            "paper_dob_eq22": (builtin, "b", lambda: None, False),
            "paper_plugin_dob": (plug, "b", lambda: None, True),
        }
        best = dict.fromkeys(cases, float("inf"))
        for _ in range(repeat):  # interleaved: every case sees the same machine load
            for name, (s, p, make, compiled) in cases.items():
                ctrl = make()
                t0 = time.perf_counter()
                loop.run(s, plants[p], ctrl, progress=False, compiled=compiled)
                best[name] = min(best[name], (time.perf_counter() - t0) / s.steps)
        for name, sec in best.items():
            out[f"plugins_{kind}_{name}_us_per_step"] = sec * 1e6
        for name, case in (("paper", "paper_python"), ("wheel_pd", "wheel_pd")):
            out[f"plugins_{kind}_{name}_own_us_per_step"] = (best[case] - best["zero"]) * 1e6
        out[f"plugins_{kind}_paper_compiled_speedup"] = best["paper_python"] / best["paper"]
        out[f"plugins_{kind}_plugin_observer_extra_us_per_step"] = (
            best["paper_plugin_dob"] - best["paper_dob_eq22"]
        ) * 1e6
    return out
