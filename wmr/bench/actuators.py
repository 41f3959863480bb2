"""wmr bench section ``actuators``: the DC motor's cost per control step beside the torque
source's, on both plants, measured in the same section.

The workload is ``tuned-velocity`` (the saturation-aware controller, the robot's motors) for
10 s of simulated time, run once with the 1.5 N m torque source and once with the DC motor of
the same clamp (:data:`wmr.actuators.DC_MOTOR`); neither limit binds there, so both runs do the
same control work and differ only by the actuator: the torque source's clip inlined in the
loop against the DC driver's ``drive()`` call (back-EMF feed-forward, speed-dependent range)
and, on the ideal plant, the exact step with back-EMF damping
(:class:`wmr.plants.damped.DampedChannel`) against the undamped one; on MuJoCo the native
``dcmotor`` against the ``motor``. Each plant is built once (compiling is not a control step);
the two actuators are timed interleaved, best of ``repeat``, so that both see the same load.
Both run the Python loop (``loop.run(..., compiled=False)``): the DC motor has no compiled
path, so on the ideal plant the torque source's compiled run (the ``ideal`` section) would
compare two loops, not two actuators.
"""

from __future__ import annotations

import time

DURATION = 10.0  # [s] simulated per timing


def bench_actuators(repeat: int) -> dict:
    from dataclasses import replace

    from wmr import loop
    from wmr.actuators import DC_MOTOR
    from wmr.plants import make_plant
    from wmr.scenario import presets

    base = presets.get("tuned-velocity").with_duration(DURATION)
    scenarios = {"torque": base, "dc": replace(base, actuator=DC_MOTOR)}
    out = {}
    for plant_kind in ("ideal", "mujoco"):
        try:
            plants = {k: make_plant(plant_kind, sc) for k, sc in scenarios.items()}
        except ImportError as exc:
            out[f"actuators_{plant_kind}"] = f"skipped: {exc}"
            continue
        best = {k: float("inf") for k in scenarios}
        for _ in range(repeat):  # interleaved: the same machine load for both
            for k, sc in scenarios.items():
                t0 = time.perf_counter()
                loop.run(sc, plants[k], progress=False, compiled=False)
                best[k] = min(best[k], time.perf_counter() - t0)
        steps = base.steps
        us = {k: 1e6 * t / steps for k, t in best.items()}
        out[f"actuators_{plant_kind}_torque_us_per_step"] = us["torque"]
        out[f"actuators_{plant_kind}_dc_us_per_step"] = us["dc"]
        out[f"actuators_{plant_kind}_dc_extra_us_per_step"] = us["dc"] - us["torque"]
        out[f"actuators_{plant_kind}_dc_over_torque"] = us["dc"] / us["torque"]
    return out
