"""Ideal model versus contact physics: one scenario on both plants, side by side.

:func:`compare` runs a scenario on the ideal plant and on the MuJoCo plant and returns both
traces, the metrics of each (:func:`wmr.analysis.metrics.compute` plus the effective-disturbance
metrics below) and their difference. :func:`write` puts a comparison on disk::

    report.md          the actuator both plants used, the metrics table per plant and their
                       difference (commanded and applied torque apart); what delta means
    comparison.json    {"scenario", "actuator", "controller", "ideal": {...}, "mujoco": {...},
                        "difference": {...}}
    *.png              overlaid figures (velocities, errors, torques, observer, path, difference)
    trace-ideal.npz, trace-mujoco.npz, scenario.toml

**delta on the MuJoCo plant.** The trace's ``delta_v`` / ``delta_w`` hold only the injected
``d + m v_d'``; the observers, however, see everything the nominal model ``m e'' = tau - delta``
does not explain (slope gravity, rolling and contact friction, payload inertia, tyre compliance,
motor clipping). The comparison therefore scores both plants against the *effective* lumped
disturbance ``dbar_k = tau_k - m (e'_{k+1} - e'_k) / dt``
(:func:`wmr.analysis.responses.effective_disturbance`, with the applied, clipped torque): the
``*_eff_*`` metrics. On the ideal plant ``dbar`` is the step-mean of the true delta.

**The actuator** is the scenario's ``[actuator]``, applied identically by both plants
(:mod:`wmr.actuators`), so a difference between them is contact physics, not a motor limit.
The report states it, and keeps the torques apart: ``max_abs_tau_*`` is what the controller
commanded, ``max_abs_tau_*_applied`` what the motors delivered, ``max_abs_tau_*_demand`` eq. 22's
torque before the saturation-aware controller's own limit, ``saturated_fraction`` the share of
samples where the motors delivered less than eq. 22 demanded.

``difference`` holds ``mujoco - ideal`` for every metric both plants have, and the pointwise
plant differences: ``max_abs_dv`` [m/s], ``max_abs_domega`` [rad/s] (largest ``|v_mujoco -
v_ideal|`` over the run), ``max_pos_diff`` [m] (largest distance between the two robots' P in
the plane) and ``final_pos_diff`` [m].
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wmr.analysis import metrics as M
from wmr.analysis import responses as A
from wmr.outputs.report import fmt, json_clean, md_table
from wmr.scenario import Scenario
from wmr.trace import Trace

PLANTS = ("ideal", "mujoco")
# Pointwise plant differences (units for the report).
DIFFERENCE_KEYS = {
    "max_abs_dv": "m/s",
    "max_abs_domega": "rad/s",
    "max_pos_diff": "m",
    "final_pos_diff": "m",
    "max_abs_dtheta": "rad",
}
UNITS = {
    "de_v": "m/s",
    "de_w": "rad/s",
    "e_v": "m",
    "e_w": "rad",
    "dob_error_v": "N",
    "dob_error_w": "N m",
    "tau_r": "N m",
    "tau_l": "N m",
    "pos_error": "m",
    "theta_e": "rad",
    "slip_v": "m/s",
    "slip_w": "rad/s",
    "delta_v": "N",
    "delta_w": "N m",
    "delta_hat_v": "N",
    "delta_hat_w": "N m",
    "_applied": "N m",
    "_demand": "N m",
    "saturated_fraction": "-",
}


def _unit(key: str) -> str:
    if key in DIFFERENCE_KEYS:
        return DIFFERENCE_KEYS[key]
    for suffix, unit in UNITS.items():
        if key.endswith(suffix):
            return unit
    return ""


@dataclass
class Comparison:
    """Both runs of one scenario: traces, effective disturbances, metrics and differences."""

    scenario: Scenario
    traces: dict[str, Trace]
    effective: dict[str, dict[str, np.ndarray]]
    metrics: dict[str, dict[str, float]]
    difference: dict[str, float]
    notes: list[str] = field(default_factory=list)

    @property
    def actuator(self) -> dict:
        """The actuator both plants used (:meth:`wmr.actuators.Actuator.metadata`)."""
        return (
            self.traces["ideal"].meta.get("actuator") or self.scenario.actuator.build().metadata()
        )

    def as_dict(self) -> dict:
        """The content of comparison.json (non-finite numbers as null)."""
        return json_clean(
            {
                "scenario": self.scenario.name,
                "mode": self.scenario.mode,
                "duration": self.scenario.duration,
                "actuator": self.actuator,
                "controller": self.traces["ideal"].meta.get("controller", {}),
                **{p: self.metrics[p] for p in PLANTS},
                "difference": self.difference,
            }
        )


def effective_metrics(trace: Trace, eff: dict[str, np.ndarray]) -> dict[str, float]:
    """Scores against the effective lumped disturbance: ``rms_eff_dob_error_*`` (whole run, the
    last record excluded: it has no next sample), ``ss_rms_eff_dob_error_*`` (final 20 %), and
    the final-20 % means ``ss_mean_eff_delta_*`` and ``ss_mean_delta_hat_*``."""
    n = len(trace) - 1
    ss = slice(n - max(1, int(math.ceil(0.2 * n))), n)
    out = {}
    for ch, key in (("v", "v"), ("omega", "w")):
        err = (eff[ch] - trace[f"delta_hat_{key}"])[:n]
        out[f"rms_eff_dob_error_{key}"] = float(np.sqrt(np.mean(err**2)))
        out[f"ss_rms_eff_dob_error_{key}"] = float(np.sqrt(np.mean(err[ss] ** 2)))
        out[f"ss_mean_eff_delta_{key}"] = float(np.mean(eff[ch][ss]))
        out[f"ss_mean_delta_hat_{key}"] = float(np.mean(trace[f"delta_hat_{key}"][ss]))
    return out


def plant_difference(ideal: Trace, mujoco: Trace) -> dict[str, float]:
    """Pointwise differences of two traces on the same time grid (see module docstring)."""
    if len(ideal) != len(mujoco) or not np.array_equal(ideal["t"], mujoco["t"]):
        raise ValueError("traces are not on the same time grid")
    dpos = np.hypot(mujoco["x"] - ideal["x"], mujoco["y"] - ideal["y"])
    return {
        "max_abs_dv": float(np.max(np.abs(mujoco["v"] - ideal["v"]))),
        "max_abs_domega": float(np.max(np.abs(mujoco["omega"] - ideal["omega"]))),
        "max_pos_diff": float(np.max(dpos)),
        "final_pos_diff": float(dpos[-1]),
        "max_abs_dtheta": float(np.max(np.abs(mujoco["theta"] - ideal["theta"]))),
    }


def compare(
    scenario: Scenario, plants: dict | None = None, progress: bool | None = False
) -> Comparison:
    """Run ``scenario`` on both plants. ``plants``: optional prebuilt ``{"ideal": Plant,
    "mujoco": Plant}`` (the CLI builds them before writing anything)."""
    from wmr import loop

    plants = plants or {}
    traces = {p: loop.run(scenario, plants.get(p, p), progress=progress) for p in PLANTS}
    return from_traces(scenario, traces)


def from_traces(scenario: Scenario, traces: dict[str, Trace]) -> Comparison:
    """The comparison of two finished runs."""
    acts = [traces[p].meta.get("actuator") for p in PLANTS]
    if None not in acts and acts[0] != acts[1]:
        raise ValueError(f"the plants ran different actuators: {acts[0]} and {acts[1]}")
    # the effective disturbance is that of a velocity loop (its command v_ref); the observer's
    # scores need an estimate (delta_hat): a plug-in controller may have neither
    eff = {p: A.effective_disturbance(traces[p]) if "v_ref" in traces[p] else {} for p in PLANTS}
    mets = {}
    for p in PLANTS:
        scored = eff[p] and "delta_hat_v" in traces[p]
        mets[p] = {
            **M.compute(traces[p]),
            **(effective_metrics(traces[p], eff[p]) if scored else {}),
        }
    diff = {k: mets["mujoco"][k] - mets["ideal"][k] for k in mets["ideal"] if k in mets["mujoco"]}
    diff.update(plant_difference(traces["ideal"], traces["mujoco"]))
    notes = []
    warn = traces["mujoco"].meta.get("mujoco_warnings") or {}
    if warn:
        notes.append(f"MuJoCo warnings: {warn}")
    if scenario.arena.incline or scenario.arena.low_friction_patch or scenario.arena.obstacles:
        notes.append(
            "The arena (incline, friction patch, obstacles) exists on the MuJoCo plant "
            "only; the ideal plant runs the same scenario on a flat, uniform floor."
        )
    if scenario.record_every != 1:
        notes.append(
            f"record_every = {scenario.record_every}: the effective disturbance is "
            f"approximate (exact only for record_every = 1)."
        )
    return Comparison(scenario, traces, eff, mets, diff, notes)


def metrics_table(c: Comparison) -> list[str]:
    """``| metric | unit | ideal | mujoco | mujoco - ideal |``, one row per metric of either
    plant (blank where a plant lacks it; numbers by :func:`wmr.outputs.report.fmt`)."""
    keys = list(dict.fromkeys([*c.metrics["ideal"], *c.metrics["mujoco"]]))
    rows = [
        [k, _unit(k)]
        + [fmt(c.metrics[p][k]) if k in c.metrics[p] else "" for p in PLANTS]
        + [fmt(c.difference[k]) if k in c.difference else ""]
        for k in keys
    ]
    return md_table(["metric", "unit", "ideal", "mujoco", "mujoco - ideal"], rows)


def difference_table(c: Comparison) -> list[str]:
    return md_table(
        ["plant difference", "unit", "value"],
        [[k, unit, fmt(c.difference[k])] for k, unit in DIFFERENCE_KEYS.items()],
    )


def actuator_text(c: Comparison) -> str:
    """One sentence: the actuator both plants used, and whether the controller knew its
    limits (the saturation-aware variants) or eq. 22 ran as it is."""
    a = c.actuator
    if a.get("kind") == "dc":
        what = (
            f"a geared DC motor per wheel (G = {a['gear_ratio']:g}, k_t = "
            f"{a['torque_constant']:g} N m/A, k_e = {a['back_emf_constant']:g} V s/rad, "
            f"R_w = {a['resistance']:g} Ohm, V = {a['supply_voltage']:g} V, current limit "
            f"{a['current_limit']} A, torque clamp {a['torque_limit']} N m): stall torque "
            f"{a['stall_torque']:.4g} N m, no-load wheel speed {a['no_load_speed']:.4g} rad/s"
        )
    elif a.get("torque_limit") in ("inf", None):
        what = "an unlimited torque source (the paper's model has no actuator)"
    else:
        what = f"a torque source limited to +-{a['torque_limit']:g} N m per wheel"
    aw = c.scenario.controller.anti_windup
    ctrl = (
        'eq. 22 as it is (anti_windup = "none": the observer is fed the commanded torque)'
        if aw == "none"
        else f'the saturation-aware controller (anti_windup = "{aw}", allocation = '
        f'"{c.scenario.controller.allocation}")'
    )
    return (
        f"**Actuator** (the same on both plants): {what}. Controller: {ctrl}. Commanded "
        f"(`tau_*`), demanded by eq. 22 (`tau_*_demand`, aware variants) and applied "
        f"(`tau_*_applied`) torques are reported apart."
    )


DELTA_TEXT = """\
**What delta means here.** The controller's nominal model is `m e'' = tau - delta` per channel.
On the ideal plant delta = d + m v_d' exactly (the trace's `delta_*`, `rms_dob_error_*`). On the
MuJoCo plant the trace's `delta_*` is only the injected wrench d + m v_d'; slope gravity,
rolling and contact friction, payload inertia and tyre compliance are part of what the
observer estimates too (and, for an observer fed the commanded torque, any motor clipping).
Both plants are therefore also scored against the *effective* lumped disturbance, measured
from the trace by the exact per-step identity `dbar_k = tau_k - m (e'_{k+1} - e'_k) / dt` with
the torque actually applied (the command clipped by the motors, on both plants;
`wmr.analysis.responses.effective_disturbance`): the `*_eff_*` metrics and the dashed curves of
observer.png. On the ideal plant dbar is the step-mean of the true delta (with a DC motor, also
the back-EMF's change of the torque within the step: the applied torque is that at its start).
"""


def write_report(path: Path, c: Comparison, figures: dict[str, str]) -> None:
    sc = c.scenario
    lines = [
        f"# wmr compare: {sc.name}",
        "",
        f"{sc.description}" if sc.description else "",
        "",
        f"Mode {sc.mode}, {sc.duration:g} s at control_dt = {sc.control_dt:g} s; observer "
        f"{sc.observer.kind}"
        + (
            f" (gamma = {sc.observer.gamma[0]:g}, {sc.observer.gamma[1]:g} rad/s)"
            if sc.observer.kind == "dob"
            else ""
        )
        + (f"; tracking law {sc.tracking.law}" if sc.mode == "trajectory" else "")
        + ".",
        "",
        actuator_text(c),
        "",
    ]
    lines += [f"- {n}" for n in c.notes]
    lines += [
        "",
        "## Plant difference",
        "",
        "Largest pointwise difference between the two runs (MuJoCo minus ideal).",
        "",
        *difference_table(c),
        "",
        "## Metrics",
        "",
        "Definitions: `wmr.analysis.metrics` (rms over the whole run, ss_ = final 20 %, "
        "final_abs = largest |value| over the final 5 %), "
        "`wmr.analysis.compare.effective_metrics`.",
        "",
        *metrics_table(c),
        "",
        DELTA_TEXT,
        "## Figures",
        "",
    ]
    for fname, caption in figures.items():
        lines += [f"### {caption}", "", f"![{caption}]({fname})", ""]
    path.write_text("\n".join(lines) + "\n")


def figures(c: Comparison) -> dict[str, tuple[str, object]]:
    """``{stem: (caption, Figure)}`` of the comparison (each figure whose signals both runs
    have: a plug-in controller records no velocity command or observer estimate of its own)."""
    from wmr import plots

    runs = [(p, c.traces[p]) for p in PLANTS]
    have = set.intersection(*(set(c.traces[p].names) for p in PLANTS))
    wanted = {
        "velocities": (
            "v_ref",
            "v and omega against their references",
            lambda: plots.velocities(runs, None),
        ),
        "velocity_errors": (
            "de_v",
            "velocity errors e' = v - v_d",
            lambda: plots.velocity_errors(runs),
        ),
        "torques": (
            "tau_r",
            "wheel torques: commanded, demanded by eq. 22 (aware controller) "
            "and applied by the motors (the same actuator on both plants)",
            lambda: plots.torques(runs),
        ),
        "observer": (
            "delta_hat_v",
            "delta_hat against the effective lumped disturbance",
            lambda: plots.observer_compare([(p, c.traces[p], c.effective[p]) for p in PLANTS]),
        ),
        "path": (
            "x",
            "xy path" + (" with the reference" if c.scenario.mode == "trajectory" else ""),
            lambda: plots.path(runs),
        ),
        "difference": (
            "x",
            "MuJoCo minus ideal: v, omega, position",
            lambda: plots.plant_difference(c.traces["ideal"], c.traces["mujoco"]),
        ),
    }
    figs = {
        stem: (caption, make()) for stem, (needs, caption, make) in wanted.items() if needs in have
    }
    if c.scenario.mode == "trajectory":
        figs["position_errors"] = ("position errors x_e, y_e", plots.position_errors(runs, None))
    return figs


def write(directory: Path, c: Comparison) -> list[str]:
    """Write the comparison into the existing ``directory``; return the file names."""
    from wmr import plots
    from wmr import scenario as S

    directory = Path(directory)
    files = []
    (directory / "comparison.json").write_text(json.dumps(c.as_dict(), indent=2) + "\n")
    (directory / "scenario.toml").write_text(S.dumps(c.scenario))
    files += ["comparison.json", "scenario.toml"]
    for p in PLANTS:
        c.traces[p].save(directory / f"trace-{p}.npz")
        files.append(f"trace-{p}.npz")
    captions = {}
    for stem, (caption, fig) in figures(c).items():
        plots.save(fig, directory / f"{stem}.png")
        captions[f"{stem}.png"] = caption
        files.append(f"{stem}.png")
    write_report(directory / "report.md", c, captions)
    files.append("report.md")
    return files
