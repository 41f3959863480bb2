"""``wmr bench --only plugins``: what a plug-in costs per control step, beside the built-in
path, on both plants, all measured in the same run (interleaved, best of N).

* ``zero``: a controller that returns (0, 0): the loop and the plant alone (the floor);
* ``paper``: the built-in :class:`wmr.paper_controller.PaperController` (closures, fused
  observer step): the default path;
* ``wheel_pd``: a plug-in :class:`wmr.api.Controller` written in plain Python, a PD on the
  wheel speeds (the kind of class a user writes first);
* ``paper_type2``: the paper's controller with the plug-in observer of
  ``examples/type2_dob.py`` (built through the registry, so wrapped in
  :class:`wmr.plugin_values.Checked`), beside ``paper`` with the built-in DOB on the same scenario.

Reported per plant: microseconds per control step of each, and each controller's own cost
(its time minus ``zero``'s).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from wmr.api import Controller

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


class WheelPD(Controller):
    """``tau = kp (w_d - w) - kd w'`` per wheel [N m], w_d from (v_d, omega_d) [rad/s]."""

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


class Zero(Controller):
    name = "zero"

    def compute(self, m):
        return 0.0, 0.0


def bench_plugins(repeat: int) -> dict:
    from wmr import loop, presets
    from wmr import scenario as S
    from wmr.params import ObserverParams
    from wmr.plants import make_plant

    sc = presets.get("tuned-velocity").with_duration(10.0)
    t2 = S.load(EXAMPLES / "type2_dob.toml").with_duration(10.0)
    t2_builtin = replace(t2, observer=ObserverParams(kind="dob", gamma=(20.0, 20.0)))
    out = {}
    for kind in ("ideal", "mujoco"):
        plants = {"a": make_plant(kind, sc), "b": make_plant(kind, t2)}
        cases = {
            "zero": (sc, "a", Zero),
            "paper": (sc, "a", lambda: None),
            "wheel_pd": (sc, "a", WheelPD),
            "paper_dob_type2_scenario": (t2_builtin, "b", lambda: None),
            "paper_type2": (t2, "b", lambda: None),
        }
        best = dict.fromkeys(cases, float("inf"))
        for _ in range(repeat):  # interleaved: every case sees the same machine load
            for name, (s, p, make) in cases.items():
                ctrl = make()
                t0 = time.perf_counter()
                loop.run(s, plants[p], ctrl, progress=False)
                best[name] = min(best[name], (time.perf_counter() - t0) / s.steps)
        for name, sec in best.items():
            out[f"plugins_{kind}_{name}_us_per_step"] = sec * 1e6
        for name in ("paper", "wheel_pd"):
            out[f"plugins_{kind}_{name}_own_us_per_step"] = (best[name] - best["zero"]) * 1e6
        out[f"plugins_{kind}_type2_observer_extra_us_per_step"] = (
            best["paper_type2"] - best["paper_dob_type2_scenario"]
        ) * 1e6
    return out
