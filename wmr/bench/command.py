"""wmr benchmark: speed of the closed loop, reported as rates and ratios measured in one run.

    wmr bench [--only ideal,mujoco,render,...] [--repeat N] [--json FILE]
    python -m wmr.bench ...                # the same

Part of the package (not a script of the checkout), so that it runs from an installed wheel.

* ideal: closed-loop control steps per second on the ideal plant (``paper-velocity``;
  observer + controller + disturbance + trace logging). Target: >= 100,000 / s on one core.
* mujoco: raw ``mj_step`` calls per second on the compiled scene, and closed-loop MuJoCo
  control steps per second, same model and timestep; their ratio is simulated seconds per
  wall second of the closed loop over that of the physics alone. Target: >= 0.6. Beside it
  the same run on the Python loop, and the run's own applied torques replayed through
  ``mujoco.rollout`` (the physics without the controller): the closed loop over that is the
  ``mujoco_rollout_ratio``, target >= 0.8.
* render: frames per second at 640x480 (fast and pretty) and the wall time of a default
  ``paper-circle`` render. Targets: >= 100 fps fast; a 20 s, 30 fps video in < 15 s.
* startup: a new process's first short run, cold (the compiled kernels built, as after an
  install) and warm (loaded from the cache), beside the import alone [s].

Numbers are printed, never asserted: timing on a shared 2-core machine is not a test. Bad
arguments are one line ``wmr: error: <field>: ...`` and exit status 2, before any timing.
"""

from __future__ import annotations

import errno
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from wmr import _validate as V
from wmr.bench.actuators import bench_actuators
from wmr.bench.batch import bench_batch
from wmr.bench.plugins import bench_plugins
from wmr.bench.startup import bench_startup
from wmr.bench.sweep import bench_sweep
from wmr.cli import Parser  # wmr's one-line usage errors (importing wmr sets MUJOCO_GL=egl)
from wmr.errors import ConfigError

MAX_REPEAT = 100


def _best_rate(fn, steps: int, repeat: int) -> float:
    """Best-of-``repeat`` rate of ``fn()`` doing ``steps`` units of work [1/s]."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return steps / best


def bench_ideal(repeat: int) -> dict:
    from wmr import loop
    from wmr.scenario import presets

    sc = presets.get("paper-velocity").with_duration(20.0)
    rate = _best_rate(lambda: loop.run(sc, "ideal", progress=False), sc.steps, repeat)
    circle = presets.get("paper-circle").with_duration(20.0)
    rate_c = _best_rate(lambda: loop.run(circle, "ideal", progress=False), circle.steps, repeat)
    out = {
        "ideal_paper_velocity_steps_per_s": rate,
        "ideal_paper_circle_steps_per_s": rate_c,
        "ideal_target_steps_per_s": 100_000,
    }
    # trajectories whose speeds vary: the compiled loop reads them from a table that the
    # reference's own (Python) method fills before the run, which then sets much of the pace;
    # the Python loop evaluates the same method per step
    for name in ("tuned-lemniscate", "tuned-spline"):
        path = presets.get(name).with_duration(10.0)
        key = name.replace("-", "_")
        for suffix, compiled in (("", True), ("_python", False)):
            out[f"ideal_{key}{suffix}_steps_per_s"] = _best_rate(
                lambda p=path, c=compiled: loop.run(p, "ideal", progress=False, compiled=c),
                path.steps,
                repeat,
            )
    return out


def bench_mujoco(repeat: int) -> dict:
    try:
        from wmr.plants.mujoco import MujocoPlant
    except ImportError as exc:
        return {"mujoco": f"skipped: {exc}"}
    import mujoco
    import numpy as np
    from mujoco import rollout

    from wmr import loop
    from wmr.scenario import presets

    sc = presets.get("paper-velocity").with_duration(10.0)
    # One plant, built once (compiling the MJCF is not part of a control step); run() resets it.
    plant = MujocoPlant.from_scenario(sc)
    model, data = plant.model, plant.data
    substeps = plant.substeps
    n_phys = sc.steps * substeps

    def raw():
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.qvel[0] = 2.0  # moving, so the contacts roll as in the closed loop
        step = mujoco.mj_step
        for _ in range(n_phys):
            step(model, data)

    # the closed loop's own applied torques, replayed through MuJoCo's rollout from the state
    # the closed loop starts from: the physics of the run without the controller
    trace = loop.run(sc, plant, progress=False)
    u = np.stack([trace["tau_r_applied"][:-1], trace["tau_l_applied"][:-1]], axis=1)
    control = np.zeros((1, n_phys, model.nu))
    control[0, :, plant._act_r] = np.repeat(u[:, 0], substeps)
    control[0, :, plant._act_l] = np.repeat(u[:, 1], substeps)
    plant.reset(loop.initial_pose(sc), sc.initial.v, sc.initial.omega)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(model, full))
    mujoco.mj_getState(model, data, state0, full)
    replay = mujoco.MjData(model)

    def replayed():
        rollout.rollout(model, replay, state0[None], control)

    # Interleaved, best of each: both see the same machine load (this is a shared 2-core VM).
    raw_rate = loop_rate = python_rate = rollout_rate = 0.0
    for _ in range(repeat):
        raw_rate = max(raw_rate, _best_rate(raw, n_phys, 1))  # physics steps / s
        loop_rate = max(
            loop_rate, _best_rate(lambda: loop.run(sc, plant, progress=False), sc.steps, 1)
        )
        python_rate = max(
            python_rate,
            _best_rate(lambda: loop.run(sc, plant, progress=False, compiled=False), sc.steps, 1),
        )
        rollout_rate = max(rollout_rate, _best_rate(replayed, sc.steps, 1))  # control steps
    phys_dt = model.opt.timestep
    return {
        "mujoco_timestep_s": phys_dt,
        "mujoco_substeps": substeps,
        "mujoco_raw_mj_step_per_s": raw_rate,
        "mujoco_closed_loop_steps_per_s": loop_rate,
        "mujoco_python_loop_steps_per_s": python_rate,
        "mujoco_rollout_steps_per_s": rollout_rate,
        # simulated seconds per wall second: closed loop vs physics alone, same model and dt
        "mujoco_ratio": (loop_rate * sc.control_dt) / (raw_rate * phys_dt),
        "mujoco_ratio_target": 0.6,
        # the closed loop (compiled) over the same torques through mujoco.rollout
        "mujoco_rollout_ratio": loop_rate / rollout_rate,
        "mujoco_rollout_ratio_target": 0.8,
        "mujoco_compiled_speedup": loop_rate / python_rate,
    }


def bench_render(repeat: int) -> dict:
    try:
        from wmr import render
    except ImportError as exc:
        return {"render": f"skipped: {exc}"}
    return render.benchmark(repeat=repeat)


#: The sections by ``--only`` name, each ``fn(repeat) -> dict`` of measured figures; the topics of
#: their own live beside this module (wmr/bench/<topic>.py).
SECTIONS = {
    "ideal": bench_ideal,
    "mujoco": bench_mujoco,
    "render": bench_render,
    "plugins": bench_plugins,
    "sweep": bench_sweep,
    "actuators": bench_actuators,
}
SECTIONS["batch"] = bench_batch  # many runs at once: wmr/bench/batch.py
SECTIONS["startup"] = bench_startup  # a new process's first compiled run: wmr/bench/startup.py


def _parse(argv: list[str] | None):
    parser = Parser(prog="wmr bench", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--only",
        default=",".join(SECTIONS),
        metavar="LIST",
        help=f"comma-separated sections: {', '.join(SECTIONS)} (default: all)",
    )
    parser.add_argument(
        "--repeat", type=int, default=3, metavar="N", help="best of N timings, N >= 1 (default 3)"
    )
    parser.add_argument(
        "--json",
        metavar="FILE",
        help="also write the results to this new JSON file (never replaced)",
    )
    args = parser.parse_args(argv)
    chosen = [s.strip() for s in args.only.split(",") if s.strip()]
    if not chosen:
        raise ConfigError(f"only: expected a comma-separated list of {', '.join(SECTIONS)}")
    for s in chosen:
        if s not in SECTIONS:
            raise ConfigError(f"only: {s!r} is not one of {', '.join(SECTIONS)}")
    if not 1 <= args.repeat <= MAX_REPEAT:  # each repeat costs seconds: bound it
        raise ConfigError(
            f"repeat: expected an integer in [1, {MAX_REPEAT}], got {V.show(args.repeat)}"
        )
    if args.json is not None:
        _check_json_target(args.json)
    return chosen, args


def _check_json_target(name: str) -> None:
    """``--json FILE`` before any timing: a new file name in an existing, writable directory
    (probed by creating and removing a temporary file there), short enough for the file
    system. ConfigError naming the path otherwise."""
    path = Path(name)
    if not name.strip() or "\0" in name:
        raise ConfigError(f"json: expected a file name, got {name!r}")
    parent = path.absolute().parent
    try:
        name_max = os.pathconf(parent if parent.is_dir() else "/", "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    if len(os.fsencode(path.name)) > name_max:
        raise ConfigError(
            f"json: cannot write {name[:60]!r}...: the name is longer than the "
            f"{name_max} bytes the file system allows"
        )
    try:
        if path.is_dir():
            raise ConfigError(f"json: expected a file name, got {name!r}")
        if path.exists() or path.is_symlink():
            raise ConfigError(f"json: {name!r} exists (remove it or give a new name)")
        if not parent.is_dir():
            raise ConfigError(f"json: the directory of {name!r} does not exist")
    except OSError as exc:  # a path too long, a loop of links
        raise ConfigError(f"json: cannot write {name[:160]!r}: {exc.strerror or exc}") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".wmr-bench-probe-", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"json: cannot write {name!r}: {exc.strerror or exc}") from None


def _write_json(name: str, results: dict) -> None:
    """Write ``results`` to the new file ``name``, never replacing one: the JSON goes to a
    temporary file beside it, then ``os.link`` gives it its name (it fails if the name exists,
    whoever made it meanwhile). File-system faults (no space, read-only) are ConfigError."""
    path = Path(name)
    text = json.dumps(results, indent=2) + "\n"
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=".wmr-bench-", suffix=".json", dir=path.absolute().parent)
        with os.fdopen(fd, "w") as f:
            f.write(text)
        try:
            os.link(tmp, path)
        except OSError as exc:
            if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP):
                raise
            with open(path, "x") as f:  # no hard links here: create-exclusive instead
                f.write(text)
    except FileExistsError:
        raise ConfigError(
            f"json: {name!r} exists (made while the benchmark ran; the results are printed above)"
        ) from None
    except OSError as exc:
        raise ConfigError(
            f"json: cannot write {name!r}: {exc.strerror or exc} (the results are printed above)"
        ) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


# --- the machine the figures were measured on (printed first, and in the JSON) ---------------


def machine() -> dict:
    """CPU model, cores and the versions that set the speed: Python, NumPy, MuJoCo."""
    import platform

    import numpy

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(
                (ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu
            )
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    try:
        import mujoco

        mj = mujoco.__version__
    except ImportError:
        mj = "not installed"
    return {
        "date": time.strftime("%Y-%m-%d"),  # when it was measured (docs/performance.md shows it)
        "cpu": cpu,
        "cores": os.cpu_count(),
        "cores_usable": usable,
        "system": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "mujoco": mj,
        "wmr": _wmr_version(),
    }


def _wmr_version() -> str:
    import wmr

    return wmr.__version__


def main(argv: list[str] | None = None) -> int:
    try:
        chosen, args = _parse(argv)
    except SystemExit as exc:  # usage errors (2, one line), --help (0)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except ConfigError as exc:
        print(f"wmr: error: {exc}", file=sys.stderr)
        return 2
    # what produced the figures, beside the machine (docs/data/bench.json carries both)
    words = sys.argv[1:] if argv is None else argv
    results = {"machine": machine(), "command": " ".join(["wmr bench", *words])}
    for s in chosen:
        results.update(SECTIONS[s](args.repeat))
    width = max(len(k) for k in results)
    for k, v in results.items():
        print(f"{k:<{width}}  {v:,.3f}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    if args.json is not None:
        try:
            _write_json(args.json, results)
        except ConfigError as exc:
            print(f"wmr: error: {exc}", file=sys.stderr)
            return 2
    return 0
