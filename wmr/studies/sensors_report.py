"""What the sensor axes of the rejection and noise studies print and write: the axes
themselves, the Markdown sections and the data files (:mod:`wmr.studies.sensors` runs them).

Apart from the studies' code on purpose: :mod:`wmr.studies.noise` and
:mod:`wmr.studies.rejection` write these sections, and :mod:`wmr.studies.sensors` runs those
studies' scenarios, so one module holding both would import them and be imported by them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from wmr.outputs.report import json_clean, md_table
from wmr.studies.scenarios import OBSERVERS
from wmr.studies.writers import _cfg_dict, _g, write_rows


@dataclass(frozen=True)
class SensorAxes:
    """The sensor axes of the studies.

    Attributes:
        actuator_delays: Actuator delays [control steps].
        counts_per_rev: Encoder resolutions [counts/rev] (None: ideal encoders).
        frequencies: The rejection study's disturbance frequencies on these axes [Hz] (one a
            decade: the delay's phase lag matters at the top).
    """

    actuator_delays: tuple[int, ...] = (0, 1, 2)
    counts_per_rev: tuple[int | None, ...] = (None, 4096, 1024)
    frequencies: tuple[float, ...] = (0.5, 5.0, 50.0)
    observers: tuple[str, ...] = OBSERVERS


def _rel(a, b):
    return None if a is None or b is None or b == 0 else a / b - 1.0


def rejection_sensor_summary(rows: list[dict]) -> list[str]:
    """Markdown: the ripple per observer and sensor level at each frequency (v channel and
    omega), with the delayed prediction's deviation where there is one."""
    lines = []
    for plant in dict.fromkeys(r["plant"] for r in rows):
        table = []
        for r in rows:
            if r["plant"] != plant:
                continue
            dev = _rel(r["ripple"], r["ripple_discrete"])
            table.append(
                [
                    r["observer"],
                    r["axis"],
                    "ideal" if r["level"] is None else str(r["level"]),
                    r["channel"],
                    f"{r['frequency_hz']:.3g}",
                    f"{r['spectral_radius']:.6f}",
                    _g(r["ripple"]),
                    _g(r["ripple_discrete"]),
                    "" if dev is None else f"{dev:+.2%}",
                    f"{r['saturated_fraction']:.0%}",
                ]
            )
        lines += [
            f"### Ripple |e'|/A with actuator delay and quantized encoders, {plant} plant",
            "",
            *md_table(
                [
                    "observer",
                    "axis",
                    "level",
                    "channel",
                    "f [Hz]",
                    "rho",
                    "ripple",
                    "predicted (z^-K)",
                    "deviation",
                    "saturated",
                ],
                table,
            ),
            "",
        ]
    return lines


def noise_sensor_summary(rows: list[dict]) -> list[str]:
    """Markdown: the delay axis (with the TDE's predicted stability boundary beside what the
    runs did) and the quantization axis (white model, Weyl factor, measured)."""
    delay = [r for r in rows if r["axis"] == "actuator_delay"]
    quant = [r for r in rows if r["axis"] == "counts_per_rev"]
    lines = [
        "### Actuator delay: predicted stability and noise response",
        "",
        *md_table(
            [
                "plant",
                "observer",
                "K [steps]",
                "channel",
                "rho (predicted)",
                "rms tau",
                "predicted",
                "saturated",
            ],
            [
                [
                    r["plant"],
                    r["observer"],
                    str(r["level"]),
                    r["channel"],
                    f"{r['spectral_radius']:.6f}"
                    + ("" if r["stable_predicted"] else " (unstable)"),
                    _g(r["rms_tau"]),
                    _g(r["rms_tau_predicted"]),
                    f"{r['saturated_fraction']:.0%}" + (" diverged" if r["diverged"] else ""),
                ]
                for r in delay
            ],
        ),
        "",
        "### Encoder quantization (velocity = encoders, v channel, no other noise)",
        "",
        *md_table(
            [
                "plant",
                "observer",
                "counts/rev",
                "q/sqrt(12) [m/s]",
                "rms(v_meas - v)",
                "Weyl factor",
                "rms tau",
                "predicted (white)",
                "measured / predicted",
                "saturated",
            ],
            [
                [
                    r["plant"],
                    r["observer"],
                    "ideal" if r["level"] is None else str(r["level"]),
                    _g(r["sigma"]),
                    _g(r["rms_velocity_noise"]),
                    _g(r["weyl_factor"]),
                    _g(r["rms_tau"]),
                    _g(r["rms_tau_predicted"]),
                    _g(r["rms_tau"] / r["rms_tau_predicted"] if r["rms_tau_predicted"] else None),
                    f"{r['saturated_fraction']:.0%}",
                ]
                for r in quant
            ],
        ),
        "",
    ]
    return lines


SENSORS_TEXT = """\
Sensor axes (`wmr.studies.sensors`): actuator delay K = {delays} control steps (the plant gets
the command of k - K; predicted with z^-K on the plant's input, stability from
`wmr.analysis.stability.state_matrix(..., delay_steps=K)`), and encoders of {cprs} counts/rev with
velocity = "encoders" (quantization alone: the count error modelled as uniform and independent
per step, variance q^2/12 with q = 2 pi r / (N dt), differenced over the step; v's error is one
wheel's, since on a straight line both wheels count alike; the Weyl factor sqrt(6 f (1 - f)),
f = frac(counts per step), is what a constant speed makes of it). The TDE has no margin for
delay: one step puts the matched estimator's pair (z^2 - z + 1) on the unit circle and the
PD gains push it out (rho > 1).
"""


QUICK_AXES = SensorAxes(frequencies=(5.0,))


def write_sensor_rows(out, name: str, rows: list[dict], axes: SensorAxes) -> list[str]:
    """``<name>.csv`` and ``<name>.json`` (config: the axes) in ``out``; the names written."""
    write_rows(out / f"{name}.csv", rows)
    (out / f"{name}.json").write_text(
        json.dumps({"config": _cfg_dict(axes), "rows": json_clean(rows)}, indent=1) + "\n"
    )
    return [f"{name}.csv", f"{name}.json"]


def sensors_text(axes: SensorAxes) -> str:
    return SENSORS_TEXT.format(
        delays=", ".join(str(k) for k in axes.actuator_delays),
        cprs=", ".join("ideal" if c is None else str(c) for c in axes.counts_per_rev),
    )
