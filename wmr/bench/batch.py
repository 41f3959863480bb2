"""wmr bench section ``batch``: many runs at once (:mod:`wmr.batch`), each rate beside its
baseline measured in the same section.

* MuJoCo: raw single-robot ``mj_step`` calls per second on the ``paper-velocity`` scene, and
  the batched closed loop's robot-steps per second for N = 256 runs of it (gains and
  disturbance phases varied per run) on 1 and on 2 threads, each with its ratio to raw
  (target >= 1.5), of the whole call and of the loop without its setup (a 10-step batch of
  the same runs); beside them MuJoCo's own ``mujoco.batch.Batch`` stepping the same scene
  without a controller (target: the closed loop >= 0.9 of it), and the serial share of the
  closed loop's stepping on one thread (target <= 5 %) with the speed-up it allows at 16
  threads; and a user's plug-in controller with a batch form in the same batch against its
  per-run fallback (target >= 5x). The 1-minute load average is printed beside them: on a
  shared machine a second thread only helps when a core is free.
* ideal: single-run closed-loop steps per second (``paper-velocity``, ``paper-circle``) and
  batched run-steps per second for N = 10,000 runs (targets >= 1e7 velocity mode, >= 5e6
  trajectory mode): of the whole ``wmr.batch.run`` call, its setup (a 10-step batch of the
  same runs) and the loop alone.

Rates are best of ``repeat``; timings on a shared 2-core machine are printed, never asserted.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

MUJOCO_RUNS = 256
MUJOCO_THREADS = 2
FALLBACK_RUNS = 32  # the plug-in's per-run fallback is timed on this many of the runs
IDEAL_RUNS = 10_000
IDEAL_DURATION = 1.5  # [s]: 1,500 steps per run


def _best(fn, repeat: int) -> float:
    """Best-of-``repeat`` wall time of ``fn()`` [s]."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _ideal_runs(name: str, duration: float, n: int):
    """``n`` runs of preset ``name`` with per-run gains or initial errors (seeded)."""
    from wmr.scenario import presets

    base = presets.get(name).with_duration(duration)
    rng = np.random.default_rng(0)
    if base.mode == "velocity":
        kp = rng.uniform(2.0, 5.0, n)
        return [
            replace(base, name=f"{name}-{i}", gains=replace(base.gains, kp=(k, 3.5)))
            for i, k in enumerate(kp.tolist())
        ]
    x0 = rng.uniform(-2.0, 2.0, n)
    return [
        replace(base, name=f"{name}-{i}", initial=replace(base.initial, pose_error=(x, 1.0, 0.5)))
        for i, x in enumerate(x0.tolist())
    ]


def _mujoco_baselines(plant, runs, rate: float, repeat: int) -> dict:
    """MuJoCo's own batch alone on the scene of ``runs`` (``mujoco.batch.Batch``, the same
    N, threads and physics steps, the motors' ctrl written every control step, then
    ``step(stage=mjSTAGE_VEL)``, or one ``step(nstep=...)`` for the whole run), the batched
    closed loop's ``rate`` over it; and the serial share of the closed loop's stepping on one
    thread (the time between the compiled loop's calls, which holds the GIL) with the speed-up
    it allows at 16 threads (Amdahl, the parallel part taken to scale perfectly)."""
    import mujoco
    from mujoco import batch as mjb

    from wmr.batch.robots import mujoco_plants
    from wmr.kernel.mujoco_runs import MujocoRuns
    from wmr.loop import initial_pose

    sc = runs[0]
    n_phys = sc.steps * plant.substeps
    vel = int(mujoco.mjtStage.mjSTAGE_VEL)
    b = mjb.Batch(plant.model, len(runs), nthread=MUJOCO_THREADS, persistent=True)
    ctrl = b.bind("ctrl")

    def start():
        b.reset()
        b.bind("qvel")[:, 0] = 2.0  # moving, as the closed loop's robots
        b.forward(stage=vel)

    def per_step():
        start()
        for _ in range(sc.steps):
            ctrl[:, plant._act_r] = 0.3
            ctrl[:, plant._act_l] = 0.2
            b.step(nstep=plant.substeps, stage=vel)

    def whole():
        start()
        ctrl[:] = 0.3
        b.step(nstep=n_phys, stage=vel)

    robot_steps = len(runs) * n_phys
    step_rate = nstep_rate = 0.0
    for _ in range(repeat):
        step_rate = max(step_rate, robot_steps / _best(per_step, 1))
        nstep_rate = max(nstep_rate, robot_steps / _best(whole, 1))
    # the serial share, one thread: the stepping of the runs (not their setup) against the
    # time inside the compiled loop
    plants, _ = mujoco_plants(runs)
    share = 1.0
    for _ in range(repeat):
        mr = MujocoRuns(runs, plants, [sc.nominal.of(p.robot) for p in plants], nthread=1)
        poses = np.array([initial_pose(r) for r in runs], dtype=float).T
        mr.reset(poses, np.zeros((2, len(runs))))
        mr.kernel_s = 0.0
        t0 = time.perf_counter()
        for k0, k1 in mr.chunks(2000):
            mr.advance(k0, k1)
        wall = time.perf_counter() - t0
        share = min(share, max(wall - mr.kernel_s, 0.0) / wall)
    return {
        "batch_mujoco_batch_step_robot_steps_per_s": step_rate,
        "batch_mujoco_batch_nstep_robot_steps_per_s": nstep_rate,
        "batch_mujoco_ratio_to_batch_step": rate / step_rate,
        "batch_mujoco_ratio_to_batch_nstep": rate / nstep_rate,
        "batch_mujoco_ratio_to_batch_step_target": 0.9,
        "batch_mujoco_serial_share_1_thread": share,
        "batch_mujoco_serial_share_target": 0.05,
        "batch_mujoco_amdahl_speedup_16_threads": 1.0 / (share + (1.0 - share) / 16.0),
    }


def _plugin_batch(sc, repeat: int) -> dict:
    """A user's plug-in controller with a batch form (:class:`wmr.bench.plugins.WheelPD`,
    gains varied per run, on ``sc``: the tuned preset's limited motors) in a batch of
    :data:`MUJOCO_RUNS` MuJoCo runs on :data:`MUJOCO_THREADS` threads, against its per-run
    fallback (the single-run loop, run after run; its rate measured on
    :data:`FALLBACK_RUNS` of the runs): robot-steps per second each, and their ratio
    (target >= 5)."""
    from wmr import batch
    from wmr.batch.driver import _per_run
    from wmr.scenario.params import ControllerParams

    base = replace(
        sc,
        gains=None,
        controller=ControllerParams(kind="wmr.bench.plugins:WheelPD"),
    )
    runs = [
        replace(
            base,
            name=f"pd-{i}",
            controller=replace(base.controller, params={"kp": 0.03 + 0.0001 * i, "kd": 0.0005}),
        )
        for i in range(MUJOCO_RUNS)
    ]
    batch.run(runs[:2], "mujoco", nthread=1)  # warm
    steps = sc.steps * len(runs)
    few = runs[:FALLBACK_RUNS]
    rate = fallback = 0.0
    engine = ""
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = batch.run(runs, "mujoco", nthread=MUJOCO_THREADS)
        rate = max(rate, steps / (time.perf_counter() - t0))
        engine = res.engine
        t0 = time.perf_counter()
        _per_run(few, "mujoco", (), None)
        fallback = max(fallback, sc.steps * len(few) / (time.perf_counter() - t0))
    return {
        "batch_plugin_engine": engine,
        "batch_plugin_robot_steps_per_s": rate,
        "batch_plugin_fallback_robot_steps_per_s": fallback,
        "batch_plugin_speedup": rate / fallback,
        "batch_plugin_speedup_target": 5.0,
    }


def bench_batch(repeat: int) -> dict:
    import os

    from wmr import batch, loop
    from wmr.scenario import presets

    out: dict = {"batch_load_average_1min": os.getloadavg()[0]}  # other users' CPU load
    # -- MuJoCo: raw mj_step of the scene, then the batch on 1 and 2 threads, interleaved
    try:
        import mujoco

        from wmr.plants.mujoco import MujocoPlant
    except ImportError as exc:
        out["batch_mujoco"] = f"skipped: {exc}"
    else:
        sc = presets.get("paper-velocity").with_duration(0.5)
        plant = MujocoPlant.from_scenario(sc)
        model, data = plant.model, plant.data
        # a quarter of the batch's physics steps: long enough (~0.2 s) that a moment of a
        # free core (this machine is shared) does not flatter the baseline
        n_raw = MUJOCO_RUNS * sc.steps * plant.substeps // 4

        def raw():
            mujoco.mj_resetDataKeyframe(model, data, 0)
            data.qvel[0] = 2.0  # moving, so the contacts roll as in the closed loop
            for _ in range(n_raw):
                mujoco.mj_step(model, data)

        # the same scene (one robot model): gains and disturbance phases differ per run
        rng = np.random.default_rng(1)
        kp, phase = rng.uniform(2.0, 5.0, MUJOCO_RUNS), rng.uniform(0.0, 360.0, MUJOCO_RUNS)
        runs = [
            replace(
                sc,
                name=f"mj-{i}",
                gains=replace(sc.gains, kp=(float(k), 3.5)),
                disturbances=(
                    replace(sc.disturbances[0], phase_deg=float(p)),
                    *sc.disturbances[1:],
                ),
            )
            for i, (k, p) in enumerate(zip(kp, phase, strict=True))
        ]
        batch.run(runs[:4], "mujoco", nthread=1)  # warm: the first compile of the scene
        robot_steps = MUJOCO_RUNS * sc.steps * plant.substeps
        raw_rate = 0.0
        rates = {1: 0.0, MUJOCO_THREADS: 0.0}
        completed = 0
        for _ in range(repeat):
            raw_rate = max(raw_rate, n_raw / _best(raw, 1))
            for nthread in rates:
                t0 = time.perf_counter()
                res = batch.run(runs, "mujoco", nthread=nthread)
                rates[nthread] = max(rates[nthread], robot_steps / (time.perf_counter() - t0))
                completed = res.status.count("completed")
        short = [r.with_duration(10 * r.control_dt) for r in runs]
        t_setup = _best(lambda: batch.run(short, "mujoco", nthread=1), 1)  # 10 steps
        out.update(
            {
                "batch_mujoco_runs": MUJOCO_RUNS,
                "batch_mujoco_completed": completed,
                "batch_mujoco_raw_mj_step_per_s": raw_rate,
                "batch_mujoco_setup_s": t_setup,
            }
        )
        for nthread, rate in rates.items():
            loop_rate = robot_steps / max(robot_steps / rate - t_setup, 1e-9)
            out[f"batch_mujoco_{nthread}_thread_robot_steps_per_s"] = rate
            out[f"batch_mujoco_{nthread}_thread_ratio_to_raw"] = rate / raw_rate
            out[f"batch_mujoco_{nthread}_thread_loop_ratio_to_raw"] = loop_rate / raw_rate
        out["batch_mujoco_ratio_target"] = 1.5
        out.update(_mujoco_baselines(plant, runs, rates[MUJOCO_THREADS], repeat))
        out.update(_plugin_batch(presets.get("tuned-velocity").with_duration(0.5), repeat))
    # -- ideal: a single run's rate, then N = 10,000 runs batched (setup included, and apart)
    for name, mode, target in (
        ("paper-velocity", "velocity", 1e7),
        ("paper-circle", "trajectory", 5e6),
    ):
        single = presets.get(name).with_duration(5.0)
        t_single = _best(lambda: loop.run(single, "ideal", progress=False), repeat)  # noqa: B023
        runs = _ideal_runs(name, IDEAL_DURATION, IDEAL_RUNS)
        short = [r.with_duration(10 * r.control_dt) for r in runs]
        steps = IDEAL_RUNS * runs[0].steps
        t_batch = _best(lambda: batch.run(runs, "ideal"), repeat)  # noqa: B023
        t_setup = _best(lambda: batch.run(short, "ideal"), 1)  # noqa: B023  (10 steps)
        out.update(
            {
                f"batch_ideal_{mode}_single_steps_per_s": single.steps / t_single,
                f"batch_ideal_{mode}_runs": IDEAL_RUNS,
                f"batch_ideal_{mode}_run_steps_per_s": steps / t_batch,
                f"batch_ideal_{mode}_setup_s": t_setup,
                f"batch_ideal_{mode}_loop_run_steps_per_s": steps / max(t_batch - t_setup, 1e-9),
                f"batch_ideal_{mode}_speedup": (steps / t_batch) / (single.steps / t_single),
                f"batch_ideal_{mode}_target_run_steps_per_s": target,
            }
        )
    return out


if __name__ == "__main__":
    import sys

    for k, v in bench_batch(int(sys.argv[1]) if len(sys.argv) > 1 else 1).items():
        print(f"{k:<48} {v:,.3f}" if isinstance(v, float) else f"{k:<48} {v}")
