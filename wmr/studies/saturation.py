"""The saturation study (``wmr study saturation``, :func:`saturation_study`) and its outputs.

A circle of radius 2 m driven from rest, with no pose error: at t = 0 the velocity loop sees
``e' = -v_r`` and eq. 22 demands about ``kd_v v_r`` of forward force (plus what the tracking
law adds while the robot lags), so the reference speed ``v_r`` sets the demanded acceleration.
Gains of ``wn = 4 rad/s``, critically damped, and the DOB at ``gamma = 20 rad/s``: an
aggressive but ordinary tuning. Both plants share the actuator (default: the robot's 1.5 N m
torque motors), so the ideal plant shows saturation too. The sweep crosses the speed at which
the motors start to clip; per speed, each controller variant (``anti_windup`` none, conditional,
back-calculation; allocation scale or per-wheel) on each plant gives the final position error,
the peak demanded torque (eq. 22's, before any limit), the time the motors clipped, and whether
the run diverged (MuJoCo: the robot tips over).

The study also measures where the paper's own presets would clip on the robot's motors: each
is run on the ideal plant with its own, unlimited torque source, and the time its commanded
wheel torque exceeds the limit is reported.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wmr.actuators import ActuatorSpec
from wmr.outputs.report import json_clean, md_table
from wmr.scenario import InitialState, Scenario
from wmr.scenario.params import PAPER_ROBOT, ControllerParams, Gains, ObserverParams, TrackingParams
from wmr.scenario.references import CircleReference
from wmr.studies.writers import _cfg_dict, _g, write_rows

#: (anti_windup, allocation) of every variant the full study runs.
VARIANTS = (
    ("none", "scale"),
    ("conditional", "scale"),
    ("back-calculation", "scale"),
    ("back-calculation", "per-wheel"),
)
PAPER_PRESETS = ("paper-velocity", "paper-ramp", "paper-circle")


@dataclass(frozen=True)
class SaturationConfig:
    """Settings of the saturation study.

    Attributes:
        speeds: Reference speeds v_r [m/s] of the circle (omega_r = v_r / radius), from rest.
        variants: ``(anti_windup, allocation)`` pairs.
        plants: Plants, each with the same ``actuator``.
        duration: Of each run [s]. radius: Of the circle [m].
        wn, zeta: Natural frequency [rad/s] and damping ratio of both velocity loops
            (``Gains.from_bandwidth`` on the paper robot's inertias). gamma: DOB [rad/s].
        actuator: Shared by both plants.
        paper_duration: The paper presets' runs are cut to this [s] (None: their own).
    """

    speeds: tuple[float, ...] = (0.1, 0.25, 0.4, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5)
    variants: tuple[tuple[str, str], ...] = VARIANTS
    plants: tuple[str, ...] = ("ideal", "mujoco")
    duration: float = 20.0
    radius: float = 2.0
    wn: float = 4.0
    zeta: float = 1.0
    gamma: float = 20.0
    actuator: ActuatorSpec = field(default_factory=lambda: ActuatorSpec(torque_limit=1.5))
    paper_duration: float | None = None


QUICK_SATURATION = SaturationConfig(
    speeds=(0.1, 1.0),
    variants=(VARIANTS[0], VARIANTS[2]),
    plants=("ideal",),
    duration=8.0,
    paper_duration=5.0,
)


def saturation_scenario(
    v_r: float,
    anti_windup: str = "back-calculation",
    allocation: str = "scale",
    cfg: SaturationConfig = SaturationConfig(),
) -> Scenario:
    """The circle at ``v_r`` [m/s] from rest with the variant ``(anti_windup, allocation)``."""
    return Scenario(
        name=f"saturation-{anti_windup}-{allocation}-{v_r:g}",
        mode="trajectory",
        duration=cfg.duration,
        description=f"circle v_r = {v_r:g} m/s, radius {cfg.radius:g} m, from rest; "
        f"wn = {cfg.wn:g} rad/s, zeta = {cfg.zeta:g}, gamma = {cfg.gamma:g}",
        reference=CircleReference(v=v_r, omega=v_r / cfg.radius),
        initial=InitialState(v=0.0, omega=0.0, pose_error=(0.0, 0.0, 0.0)),
        gains=Gains.from_bandwidth(PAPER_ROBOT.inertia, cfg.wn, cfg.zeta),
        observer=ObserverParams(kind="dob", gamma=(cfg.gamma, cfg.gamma)),
        tracking=TrackingParams(rho=(1.0, 1.0, 1.0)),
        actuator=cfg.actuator,
        controller=ControllerParams(
            anti_windup=anti_windup, allocation="scale" if anti_windup == "none" else allocation
        ),
    )


def demand(trace) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 22's wheel torques [N m]: the aware variants' ``tau_*_demand``, else the command."""
    return tuple(
        trace[f"tau_{s}_demand"] if f"tau_{s}_demand" in trace else trace[f"tau_{s}"]
        for s in ("r", "l")
    )


def run_row(sc: Scenario, plant: str) -> dict:
    """One run's row: final position error [m] (NaN when it diverged), peak demanded and
    applied torque [N m], time clipped [s], largest wheel speed [rad/s], divergence."""
    from wmr import loop
    from wmr.errors import DivergedError

    cause, t_div = "", math.nan
    try:
        tr = loop.run(sc, plant, progress=False)
    except DivergedError as exc:
        tr, cause, t_div = exc.trace, exc.cause, exc.time
    dr, dl = demand(tr)
    clipped = (dr != tr["tau_r_applied"]) | (dl != tr["tau_l_applied"])
    dt = sc.control_dt * sc.record_every
    ws = [tr[k] for k in ("wheel_speed_r", "wheel_speed_l") if k in tr]
    if not ws:  # the ideal plant: rolling wheels
        r, R = PAPER_ROBOT.r, PAPER_ROBOT.R
        ws = [(tr["v"] + s * R * tr["omega"]) / r for s in (1.0, -1.0)]
    return {
        "final_pos_error": math.nan if cause else float(np.hypot(tr["x_e"][-1], tr["y_e"][-1])),
        "final_abs_theta_e": math.nan if cause else float(abs(tr["theta_e"][-1])),
        "peak_demand": float(max(np.max(np.abs(dr)), np.max(np.abs(dl)))),
        "peak_applied": float(
            max(np.max(np.abs(tr["tau_r_applied"])), np.max(np.abs(tr["tau_l_applied"])))
        ),
        "saturated_time": float(np.count_nonzero(clipped) * dt),
        "max_wheel_speed": float(max(np.max(np.abs(w)) for w in ws)),
        "diverged_at": t_div,
        "cause": cause,
    }


def saturation_study(cfg: SaturationConfig = SaturationConfig(), progress=None) -> list[dict]:
    """One row per (plant, variant, speed) (see :func:`run_row`)."""
    rows = []
    for plant in cfg.plants:
        for aw, alloc in cfg.variants:
            for v_r in cfg.speeds:
                row = {
                    "plant": plant,
                    "anti_windup": aw,
                    "allocation": alloc,
                    "v_r": v_r,
                    **run_row(saturation_scenario(v_r, aw, alloc, cfg), plant),
                }
                rows.append(row)
                if progress is not None:
                    end = (
                        f"diverged at {row['diverged_at']:.3g} s"
                        if row["cause"]
                        else f"final error {row['final_pos_error']:.3g} m"
                    )
                    progress(
                        f"{plant:<6} {aw}/{alloc} v_r = {v_r:g} m/s: {end}, peak demand "
                        f"{row['peak_demand']:.3g} N m, clipped {row['saturated_time']:.3g} s"
                    )
    return rows


def paper_clipping(cfg: SaturationConfig = SaturationConfig()) -> list[dict]:
    """Where the paper's presets would clip: each on the ideal plant with its own unlimited
    torque source; the peak commanded wheel torque and the time above the study's limit."""
    from wmr import loop
    from wmr.scenario import presets

    limit = cfg.actuator.stall_torque
    out = []
    for name in PAPER_PRESETS:
        sc = presets.get(name)
        if cfg.paper_duration is not None:
            sc = sc.with_duration(min(cfg.paper_duration, sc.duration))
        tr = loop.run(sc, "ideal", progress=False)
        peak = np.maximum(np.abs(tr["tau_r"]), np.abs(tr["tau_l"]))
        over = peak > limit
        t = tr["t"]
        out.append(
            {
                "preset": name,
                "duration": sc.duration,
                "peak_tau": float(peak.max()),
                "limit": limit,
                "time_over_limit": float(np.count_nonzero(over) * sc.control_dt * sc.record_every),
                "first_over": float(t[np.argmax(over)]) if over.any() else math.nan,
                "last_over": float(t[len(t) - 1 - np.argmax(over[::-1])])
                if over.any()
                else math.nan,
            }
        )
    return out


def clip_onset(rows: list[dict]) -> float:
    """The lowest swept speed [m/s] at which some run's motors clipped (NaN if none did)."""
    speeds = [r["v_r"] for r in rows if r["saturated_time"] > 0.0]
    return min(speeds) if speeds else math.nan


SATURATION_TEXT = """\
Circle of radius {radius:g} m from rest with no pose error, {duration:g} s per run: the
reference speed v_r sets the demanded acceleration (eq. 22 asks ~kd_v v_r at t = 0). Gains
wn = {wn:g} rad/s, zeta = {zeta:g} on both channels, DOB gamma = {gamma:g} rad/s; both plants
share the actuator ({actuator}). Final error: |(x_e, y_e)| at the end (blank: the run diverged,
MuJoCo's robot tipped over). Peak demand: eq. 22's largest wheel torque before any limit
(anti_windup = "none" sends it, the actuator clips it; the aware variants fit it into the
limit first). Clipped: the time the motors delivered less than eq. 22 demanded.
"""


def saturation_summary(rows: list[dict], paper: list[dict], cfg: SaturationConfig) -> list[str]:
    head = [
        "plant",
        "anti_windup",
        "allocation",
        "v_r [m/s]",
        "final error [m]",
        "peak demand [N m]",
        "clipped [s]",
        "max wheel speed [rad/s]",
        "diverged",
    ]
    table = [
        [
            r["plant"],
            r["anti_windup"],
            r["allocation"],
            f"{r['v_r']:g}",
            "" if r["cause"] else _g(r["final_pos_error"]),
            _g(r["peak_demand"]),
            _g(r["saturated_time"]),
            _g(r["max_wheel_speed"]),
            f"at {r['diverged_at']:.4g} s: {r['cause']}" if r["cause"] else "",
        ]
        for r in rows
    ]
    onset = clip_onset(rows)
    lines = [
        f"The motors first clip at v_r = {onset:g} m/s of the swept speeds.",
        "",
        *md_table(head, table),
        "",
        "## Where the paper's presets clip",
        "",
        f"Each on the ideal plant with its own unlimited torque source; time with a wheel "
        f"torque above {cfg.actuator.stall_torque:g} N m (the robot's motors).",
        "",
    ]
    lines += md_table(
        [
            "preset",
            "duration [s]",
            "peak wheel torque [N m]",
            "time above [s]",
            "first / last above [s]",
        ],
        [
            [
                p["preset"],
                f"{p['duration']:g}",
                _g(p["peak_tau"]),
                _g(p["time_over_limit"]),
                ""
                if math.isnan(p["first_over"])
                else f"{p['first_over']:.3g} / {p['last_over']:.3g}",
            ]
            for p in paper
        ],
    )
    return lines + [""]


def _actuator_words(spec: ActuatorSpec) -> str:
    if spec.kind == "torque":
        return f"torque source, +-{spec.torque_limit:g} N m per wheel"
    return (
        f"DC motor, stall {spec.stall_torque:g} N m, no-load {spec.no_load_speed:g} rad/s "
        f"at the wheel"
    )


def write_saturation(
    out: Path, rows: list[dict], paper: list[dict], cfg: SaturationConfig
) -> list[str]:
    """saturation.csv, saturation.json, saturation.png and summary.md into ``out``."""
    from wmr import plots

    write_rows(out / "saturation.csv", rows)
    conf = _cfg_dict(cfg)
    conf["variants"] = [list(v) for v in cfg.variants]
    conf["actuator"] = cfg.actuator.build().metadata()  # inf as "inf", not null
    (out / "saturation.json").write_text(
        json.dumps(
            {
                "config": json_clean(conf),
                "clip_onset": json_clean(clip_onset(rows)),
                "rows": json_clean(rows),
                "paper_presets": json_clean(paper),
            },
            indent=1,
        )
        + "\n"
    )
    plots.save(plots.saturation(rows, cfg.actuator.stall_torque), out / "saturation.png")
    text = SATURATION_TEXT.format(**{**conf, "actuator": _actuator_words(cfg.actuator)})
    lines = [
        "# wmr study saturation",
        "",
        text,
        "![saturation](saturation.png)",
        "",
        *saturation_summary(rows, paper, cfg),
    ]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    return ["saturation.csv", "saturation.json", "saturation.png", "summary.md"]


def run_command(out: Path, plants, quick: bool, progress=None) -> list[str]:
    """``wmr study saturation``: the study (``--quick``: :data:`QUICK_SATURATION`) on
    ``plants`` and the paper presets' clipping, written into ``out``; the file names."""
    from dataclasses import replace

    cfg = replace(QUICK_SATURATION if quick else SaturationConfig(), plants=tuple(plants))
    rows = saturation_study(cfg, progress=progress)
    return write_saturation(out, rows, paper_clipping(cfg), cfg)
