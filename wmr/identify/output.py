"""What ``wmr identify`` and ``wmr replay`` write: report.md, fit.json / residuals.json,
nominal.toml, the exported log and the residual figures."""

from __future__ import annotations

import json
from pathlib import Path

from wmr.identify.reduced import CHANNELS, LEVEL

#: The absolute lag-1 autocorrelation of the residual above which the report says the
#: intervals are not to be trusted (white noise: ~N(0, 1/n), 0.03 at n = 1000; unmodelled
#: dynamics: ~1)
CORRELATED = 0.3


def _g(x: float) -> str:
    return f"{x:.6g}"


def fit_report(fit, source: str) -> str:
    lines = [
        f"# Identification of {fit.name} (reduced model)",
        "",
        f"Source: `{source}`. Least squares on the summed per-step identity of the sampled loop "
        f"(wmr.identify.reduced), friction terms: {fit.friction}; "
        f"{LEVEL:.0%} intervals (Student t).",
        "",
        "| channel | parameter | estimate | 95 % interval | std error |",
        "|---|---|---|---|---|",
    ]
    for ch in (fit.v, fit.omega):
        units = dict(zip(("m", "b", "c"), CHANNELS[ch.channel][3], strict=True))
        for name in ch.names:
            lo, hi = ch.interval[name]
            label = {"m": CHANNELS[ch.channel][2], "b": "b (viscous)", "c": "c (Coulomb)"}[name]
            lines.append(
                f"| {ch.channel} | {label} [{units[name]}] | {_g(ch.estimate[name])} | "
                f"[{_g(lo)}, {_g(hi)}] | {_g(ch.std_error[name])} |"
            )
    lines += ["", "| channel | samples | residual std error | residual lag-1 autocorrelation |"]
    lines += ["|---|---|---|---|"]
    for ch in (fit.v, fit.omega):
        unit = "m/s" if ch.channel == "v" else "rad/s"
        lines.append(f"| {ch.channel} | {ch.n} | {_g(ch.sigma)} {unit} | {ch.lag1:.3f} |")
    lines.append("")
    bad = [ch.channel for ch in (fit.v, fit.omega) if abs(ch.lag1) > CORRELATED]
    if bad:
        lines += [
            f"**The residual of {', '.join(bad)} is correlated** (|lag-1| > {CORRELATED}): the "
            "model does not explain everything (unmodelled dynamics, or no noise at all), so the "
            "intervals, which assume white measurement noise, are too narrow there.",
            "",
        ]
    lines += [
        "`nominal.toml` holds the `[nominal]` table of the identified inertias, to paste into "
        "a scenario; `residuals.png` the summed-form residual and the per-step identity.",
        "",
    ]
    return "\n".join(lines)


def mjcf_report(m) -> str:
    """The section of report.md on the mjcf fit ``m`` (:class:`wmr.identify.mjcf.MjcfFit`)."""
    from wmr.identify.mjcf_model import PARAMETERS

    true = m.true is not None
    head = "| parameter | estimate | initial | bounds | 95 % interval |"
    head += " true |" if true else ""
    head += " 1 % moves the replay by |"
    lines = [
        "## MuJoCo's system identification (mjcf, `mujoco.sysid`)",
        "",
        f"The MJCF model of {m.scenario} scenario's robot, its parameters started "
        f"{m.perturb:+.0%} off the scenario's values, the log's "
        f"{'torques' if m.kind == 'torque' else 'voltages'} replayed open loop from its first "
        f"state (wmr.identify.mjcf), fitted by `mujoco.sysid.optimize` in {m.iterations} "
        f"iterations on {m.samples} samples; {LEVEL:.0%} intervals by "
        "`mujoco.sysid.calculate_intervals` (white measurement noise assumed: on a noiseless "
        "simulated log they say how tightly the data pin a parameter down, and a model error "
        "shifts the estimate outside them).",
        "",
        head,
        "|" + "---|" * (head.count("|") - 1),
    ]
    for n in m.names:
        p = PARAMETERS[n]
        lo, hi = m.bounds[n]
        hw = m.half_width[n]
        interval = (
            f"[{_g(m.estimate[n] - hw)}, {_g(m.estimate[n] + hw)}]"
            if hw < float("inf")
            else "not determined"
        )
        row = (
            f"| {p.label} [{p.unit}] | {_g(m.estimate[n])} | {_g(m.initial[n])} | "
            f"[{_g(lo)}, {_g(hi)}] | {interval} |"
        )
        if true:
            row += f" {_g(m.true[n])} |"
        sens = f"{m.sensitivity[n]:.3g}"
        row += f" {sens} |" if m.determined(n) else f" {sens} (**not determined by this log**) |"
        lines.append(row)
    red = m.reduced
    lines += [
        "",
        "The last column: the rms change of the replay (in units of each signal's spread) "
        "that a 1 % change of the parameter makes; a parameter the log does not determine "
        "keeps whatever value the optimizer left it at.",
        "",
        "| reduced inertia of the fitted model | m_v [kg] | m_w [kg m^2] |",
        "|---|---|---|",
        f"| mjcf fit (wmr.model.reduced_inertia) | {_g(red.m_v)} | {_g(red.m_w)} |",
    ]
    if m.true_reduced is not None:
        lines.append(f"| the run's robot | {_g(m.true_reduced.m_v)} | {_g(m.true_reduced.m_w)} |")
    lines += ["", "| signal | rms at the start | rms at the fit |", "|---|---|---|"]
    lines += [f"| {k} | {_g(v['start'])} | {_g(v['fit'])} |" for k, v in m.rms.items()]
    lines += [
        "",
        "`nominal.toml` holds the fitted model's reduced inertia (the reduced fit's is in "
        "`fit.json`).",
        "",
    ]
    return "\n".join(lines)


def residual_figure(fit):
    from wmr.plots.style import _figure, _finish, _line

    fig, ax = _figure(2, 2, height=2.4, width=10.0)
    t = fit.t
    for j, ch in enumerate((fit.v, fit.omega)):
        unit = "m/s" if ch.channel == "v" else "rad/s"
        force = "N" if ch.channel == "v" else "N m"
        _line(ax[0, j], t, ch.residual, color="C0", linewidth=0.8, label="y - fit")
        _finish(ax[0, j], f"{ch.channel} residual [{unit}]", None)
        _line(ax[1, j], t, ch.step_residual, color="C1", linewidth=0.8, label="d_k")
        _finish(ax[1, j], f"per-step identity d_k [{force}]")
    fig.suptitle(f"{fit.name}: residuals of the reduced fit", fontsize="medium")
    return fig


def fit_figure(fit, log):
    from wmr.plots.style import _figure, _finish, _line

    fig, ax = _figure(2)
    for j, (ch, y, unit) in enumerate(((fit.v, log.v, "m/s"), (fit.omega, log.omega, "rad/s"))):
        _line(ax[j, 0], log.t, y, color="C0", linewidth=0.8, label="measured")
        _line(ax[j, 0], log.t, ch.fitted, color="C1", linewidth=0.8, linestyle="--", label="fit")
        _finish(ax[j, 0], f"{ch.channel} [{unit}]", "time t [s]" if j else None)
    fig.suptitle(f"{fit.name}: measured and fitted velocities", fontsize="medium")
    return fig


def write_identify(tmp: Path, fit, log, source: str, figures: bool = True, mjcf=None) -> list[str]:
    """Write the identification's files into ``tmp``; return their names. ``mjcf``: the mjcf
    fit (:class:`wmr.identify.mjcf.MjcfFit`) beside the reduced one: its section in report.md,
    its "mjcf" entry in fit.json, and nominal.toml from its reduced inertia."""
    from wmr.identify.log import write_csv

    names = ["report.md", "fit.json", "nominal.toml", "log.csv"]
    report = fit_report(fit, source)
    record = {**fit.summary(), "source": source}
    if mjcf is not None:
        report += "\n" + mjcf_report(mjcf)
        record["mjcf"] = mjcf.summary()
    (tmp / "report.md").write_text(report)
    (tmp / "fit.json").write_text(json.dumps(record, indent=2, allow_nan=False) + "\n")
    (tmp / "nominal.toml").write_text(fit.nominal_toml() if mjcf is None else mjcf.nominal_toml())
    write_csv(log, tmp / "log.csv")
    if figures:
        from wmr.plots.style import save

        save(residual_figure(fit), tmp / "residuals.png")
        save(fit_figure(fit, log), tmp / "fit.png")
        names += ["residuals.png", "fit.png"]
    return names


def replay_report(name: str, plant: str, res: dict) -> str:
    lines = [
        f"# Replay of {name} on the {plant} plant",
        "",
        "The log's wheel commands replayed open loop (wmr.identify.replay); replay minus log:",
        "",
        "| signal | rms | max abs |",
        "|---|---|---|",
    ]
    lines += [f"| {k} | {_g(v['rms'])} | {_g(v['max_abs'])} |" for k, v in res.items()]
    return "\n".join(lines) + "\n"


def write_replay(tmp: Path, name: str, plant: str, trace, res: dict) -> list[str]:
    trace.save(tmp / "trace.npz")
    (tmp / "residuals.json").write_text(
        json.dumps({"log": name, "plant": plant, "residuals": res}, indent=2) + "\n"
    )
    (tmp / "report.md").write_text(replay_report(name, plant, res))
    return ["trace.npz", "residuals.json", "report.md"]


__all__ = ["fit_report", "mjcf_report", "replay_report", "write_identify", "write_replay"]
