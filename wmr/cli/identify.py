"""``wmr identify`` and ``wmr replay``: the robot's reduced model from a run or a log, and a
log's commands replayed open loop (:mod:`wmr.identify`)."""

from __future__ import annotations

from pathlib import Path

from wmr import _validate as V
from wmr.outputs.pathnames import safe_name

MODELS = ("reduced", "mjcf")


def add_arguments(sub, commands) -> None:
    """The two subparsers, calling ``commands.cmd_identify`` and ``commands.cmd_replay``."""
    from wmr.identify.reduced import FRICTION

    i = sub.add_parser(
        "identify",
        help="identify m_v, m_w and friction from a run directory or a CSV log",
        description="Least squares on the sampled loop's per-step identity (--model reduced) "
        "with 95 %% intervals; write report.md, fit.json, nominal.toml (a [nominal] table), "
        "log.csv and residual figures to --out.",
    )
    i.add_argument("input", metavar="RUN_DIR|LOG.csv", help="a `wmr run` output or a CSV log")
    i.add_argument("--model", default="reduced", metavar="MODEL", help="reduced (default) or mjcf")
    i.add_argument(
        "--friction",
        default="both",
        metavar="TERMS",
        help=f"friction terms per channel: {', '.join(FRICTION)} (default: both)",
    )
    i.add_argument(
        "--scenario",
        metavar="SCENARIO",
        help="mjcf: the robot the fit starts from (default: the run's own scenario.toml, or "
        "the paper robot with the log's geometry)",
    )
    i.add_argument(
        "--perturb",
        type=float,
        default=0.0,
        metavar="FRACTION",
        help="mjcf: start every parameter FRACTION off the scenario's value (0.3: 30 %% high)",
    )
    i.add_argument(
        "--params",
        metavar="NAMES",
        help="mjcf: comma-separated parameters to fit (default: all the log identifies: "
        "chassis_mass, chassis_yaw_inertia, tyre_friction; motor_resistance, motor_constant "
        "with a voltage log)",
    )
    i.add_argument(
        "--out", metavar="DIR", help="output directory (default: results/identify-<name>)"
    )
    i.add_argument("--force", action="store_true", help="replace a non-empty --out")
    i.add_argument("--no-figures", action="store_true", help="write data only, no PNGs")
    i.set_defaults(func=commands.cmd_identify)

    r = sub.add_parser(
        "replay",
        help="replay a log's wheel commands open loop; residual per signal",
        description="Replay the logged wheel torques (or voltages, on a DC motor) open loop on "
        "a plant and report replay minus log per signal; write trace.npz, residuals.json and "
        "report.md to --out.",
    )
    r.add_argument("input", metavar="LOG.csv", help="a CSV log (or a `wmr run` output)")
    r.add_argument("--plant", default="ideal", metavar="PLANT", help="ideal (default) or mujoco")
    r.add_argument(
        "--scenario",
        metavar="SCENARIO",
        help="the robot and actuator to replay on (default: the paper robot, unlimited torques)",
    )
    r.add_argument(
        "--out", metavar="DIR", help="output directory (default: results/replay-<name>-<plant>)"
    )
    r.add_argument("--force", action="store_true", help="replace a non-empty --out")
    r.set_defaults(func=commands.cmd_replay)


def cmd_identify(args) -> int:
    from wmr.cli.inputs import output_dir
    from wmr.identify import log as L
    from wmr.identify import reduced
    from wmr.identify.output import write_identify
    from wmr.outputs import report as R

    V.choice("model", args.model, MODELS)
    V.choice("friction", args.friction, reduced.FRICTION)
    mj = None
    if args.model == "mjcf":
        from wmr.identify import mjcf

        mjcf.require()
        V.finite("perturb", args.perturb)
        start = None if args.scenario is None else R.resolve_scenario(args.scenario)
        params = None if args.params is None else tuple(s.strip() for s in args.params.split(","))
    log = L.load_input(args.input)
    fit = reduced.fit(log, args.friction)  # before the output: a fit that fails is bad input
    if args.model == "mjcf":
        mj = mjcf.fit(log, start, args.perturb, truth=_run_scenario(args.input), params=params)
    out = output_dir(args.out, Path("results") / safe_name(f"identify-{log.name}"), args.force)
    with R.OutputDir(out, force=args.force) as tmp:
        names = write_identify(tmp, fit, log, str(args.input), figures=not args.no_figures, mjcf=mj)
    for ch, key in ((fit.v, "m_v"), (fit.omega, "m_w")):
        lo, hi = ch.interval["m"]
        print(f"{key} = {ch.estimate['m']:.6g}  (95 %: [{lo:.6g}, {hi:.6g}])")
    if mj is not None:
        for n in mj.names:
            note = "" if mj.determined(n) else "  (not determined by this log)"
            print(f"mjcf {n} = {mj.estimate[n]:.6g} {mj.units[n]}{note}")
        print(f"mjcf reduced inertia: m_v = {mj.reduced.m_v:.6g}, m_w = {mj.reduced.m_w:.6g}")
    print(f"wrote {R.display_path(out)}/: {', '.join(names)}")
    return 0


def _run_scenario(spec):
    """The scenario of a ``wmr run`` output directory (its scenario.toml), or None."""
    from wmr import scenario as S

    p = Path(spec) / "scenario.toml"
    return S.load(p) if Path(spec).is_dir() and p.is_file() else None


def cmd_replay(args) -> int:
    from wmr.cli.inputs import _plant_available, output_dir
    from wmr.identify import log as L
    from wmr.identify import replay
    from wmr.identify.output import write_replay
    from wmr.outputs import report as R
    from wmr.plants import PLANTS

    V.choice("plant", args.plant, PLANTS)
    _plant_available(args.plant)
    log = L.load_input(args.input)
    base = None if args.scenario is None else R.resolve_scenario(args.scenario)
    sc = replay.replay_scenario(log, base)  # every input checked before the output exists
    out = output_dir(args.out, R.default_out(f"replay-{log.name}", args.plant), args.force)
    trace, res = replay.replay(log, args.plant, base)
    with R.OutputDir(out, force=args.force) as tmp:
        names = write_replay(tmp, log.name, args.plant, trace, res)
    print(f"{sc.name} [{args.plant}]: {len(trace)} samples replayed; replay - log:")
    for k, v in res.items():
        print(f"  {k}: rms {v['rms']:.3g}, max {v['max_abs']:.3g}")
    print(f"wrote {R.display_path(out)}/: {', '.join(names)}")
    return 0
