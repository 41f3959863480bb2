"""``wmr run`` and ``wmr render``: one scenario on one plant, optionally filmed."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from wmr import _validate as V
from wmr.cli.inputs import _make_plant, _plant_available, scenario_and_out
from wmr.errors import ConfigError, DivergedError


def cmd_run(args) -> int:
    from wmr import loop
    from wmr.outputs import report as R
    from wmr.plants import PLANTS

    V.choice("plant", args.plant, PLANTS)  # before the default --out, which is named after it
    sc, out = scenario_and_out(args, args.plant)
    if args.video:
        if args.plant != "mujoco":
            raise ConfigError(
                f"video: --video renders the MuJoCo plant; got --plant {args.plant} "
                "(use --plant mujoco)"
            )
        from wmr import render

        _plant_available("mujoco")
        render.RenderOptions(duration=sc.duration).for_scenario(sc)  # fps vs control rate
        render.ffmpeg_path()
        render.check_backend()  # before anything is written; render_to_file builds the plant
        plant = None
    else:
        plant = _make_plant(args.plant, sc)
    warn_unstable(sc)

    t0 = time.perf_counter()
    diverged = None
    with R.OutputDir(out, force=args.force) as tmp:
        try:
            if args.video:  # one simulation, filmed: the trace is bit-identical to an unfilmed run
                trace = render.render_to_file(sc, tmp / "video.mp4", duration=sc.duration)
            else:
                trace = loop.run(sc, plant)  # closes the plant
        except DivergedError as exc:  # the partial trace is a result too: written, then exit 3
            trace, diverged = exc.trace, exc
            (tmp / "video.mp4").unlink(missing_ok=True)  # --video: the aborted stream
        record, figures = R.write_run(
            tmp, sc, args.plant, trace, figures=not args.no_figures, diverged=diverged
        )
    wall = time.perf_counter() - t0
    if diverged is not None:
        _say_diverged(out, f"{sc.name} [{args.plant}]", diverged)
        raise diverged
    print(
        f"{sc.name} [{args.plant}]: {sc.duration:g} s simulated, {sc.steps} steps, "
        f"{wall:.2f} s wall" + _saturation_note(record)
    )
    keys = ["rms_de_v", "rms_de_w", "final_abs_de_v", "final_abs_de_w"]
    if sc.mode == "trajectory":
        keys += ["final_pos_error", "final_abs_theta_e"]
    print("  " + ", ".join(f"{k} = {R.fmt(record.get(k))}" for k in keys))
    print(
        f"wrote {R.display_path(out)}/: trace.npz, metrics.json, scenario.toml"
        + (f", {len(figures)} figures" if figures else "")
        + (", video.mp4" if args.video else "")
    )
    return 0


def warn_unstable(sc) -> None:
    """One stderr line before a run whose sampled loop is predicted not to be stable
    (:mod:`wmr.analysis.stability`): a warning, not a refusal (users study unstable gains too).
    Nothing for a plug-in controller or observer: there is no model of it to analyse."""
    from wmr.analysis.stability import predict
    from wmr.cli.parser import PROG
    from wmr.plants import nominal_robot

    true = nominal_robot(sc.robot)
    prediction = predict(sc, sc.nominal.of(true), true)  # the controller's model, the robot
    line = None if prediction is None else prediction.warning()
    if line is not None:
        print(f"{PROG}: warning: {line}", file=sys.stderr, flush=True)


def _saturation_note(record: dict) -> str:
    """The summary line's ending for a flagged command
    (:func:`wmr.analysis.metrics.command_saturation`), else nothing."""
    from wmr.analysis import metrics as M
    from wmr.outputs import report as R

    sat = record.get("command_saturation")
    if not sat or not sat["flagged"]:
        return ""
    return (
        f"; flagged: the {sat['compared']} exceeded {M.FLAG_RATIO:g}x the "
        f"{R.fmt(sat['limit'])} N m torque limit on {R.fmt(100 * sat['fraction_over_10x'])} % "
        f"of the samples (up to {R.fmt(sat['max_ratio'], 3)}x; metrics.json: "
        f"command_saturation)"
    )


def _say_diverged(out: Path, label: str, exc: DivergedError) -> None:
    """The stdout summary of a diverged run; the error line itself comes from main()."""
    from wmr.outputs import report as R

    n = 0 if exc.trace is None else len(exc.trace)
    print(
        f"{label}: diverged at t = {exc.time:.6g} s (step {exc.step}); {n} good samples "
        f"kept; wrote {R.display_path(out)}/ (metrics.json: status diverged)"
    )


def cmd_render(args) -> int:
    from wmr import render

    return render.cli_render(args)
