"""Identifying a mass error
========================

The loop closed (issue 16, item 5): a 30 % mass error identified from one excitation run.

The controller believes the robot 30 % lighter than it is (``[nominal] m_v = 0.7 x`` the true
m_v). One open-loop chirp (``identify-chirp``) on the plant, ``wmr identify --model reduced``
on its trace, and the identified ``[nominal]`` in the tracking scenario (``tuned-circle``):
per plant, the tracking error with the wrong, the identified and the true model, and how far
each run is from the correctly modelled one (rms of the pose-error difference).

    python examples/identification/identify_mass.py [--excitation S] [--duration S]

(Not in examples/ itself: those files are plug-ins written against wmr.api alone; this is a
script that drives wmr.) Measured: docs/identification.md.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from wmr import loop
from wmr.identify import log as L
from wmr.identify import reduced
from wmr.plants import nominal_robot
from wmr.scenario import NominalModel, presets

PLANTS = ("ideal", "mujoco")
ERROR = 0.7  # the controller's m_v is 0.7 x the true one: a 30 % mass error
TRACKING = "tuned-circle"


def identify(plant: str, duration: float = 4.0) -> reduced.ReducedFit:
    """One excitation run on ``plant`` and the reduced fit of its trace. The excitation is open
    loop: what the controller believes does not enter it."""
    sc = presets.get("identify-chirp").with_duration(duration)
    return reduced.fit(L.from_trace(loop.run(sc, plant)))


def tracking(plant: str, nominal: NominalModel, duration: float) -> dict:
    """The tracking scenario with ``nominal``: its pose-error samples and their rms [m]."""
    sc = replace(presets.get(TRACKING).with_duration(duration), nominal=nominal)
    tr = loop.run(sc, plant)
    err = np.column_stack([tr["x_e"], tr["y_e"]])
    return {"err": err, "rms": float(np.sqrt(np.mean(np.sum(err**2, axis=1))))}


def close_the_loop(plant: str, excitation: float = 4.0, duration: float = 10.0) -> dict:
    """Per model (wrong, identified, true): the tracking rms [m] and its deviation from the
    true model's run (rms of the pose-error difference [m]); with the fit."""
    true = nominal_robot()
    wrong = NominalModel(m_v=ERROR * true.m_v)
    fit = identify(plant, excitation)
    models = {"wrong": wrong, "identified": fit.nominal(), "true": NominalModel()}
    runs = {k: tracking(plant, nom, duration) for k, nom in models.items()}
    ref = runs["true"]["err"]
    rows = {
        k: {
            "m_v": nom.m_v if nom.m_v is not None else true.m_v,
            "rms_pos_error": r["rms"],
            "deviation": float(np.sqrt(np.mean(np.sum((r["err"] - ref) ** 2, axis=1)))),
        }
        for (k, nom), r in zip(models.items(), runs.values(), strict=True)
    }
    return {"fit": fit, "rows": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--excitation", type=float, default=4.0, help="excitation duration [s]")
    p.add_argument("--duration", type=float, default=10.0, help="tracking duration [s]")
    args = p.parse_args(argv)
    true = nominal_robot()
    for plant in PLANTS:
        res = close_the_loop(plant, args.excitation, args.duration)
        fit = res["fit"]
        lo, hi = fit.v.interval["m"]
        print(
            f"[{plant}] true m_v = {true.m_v:.6g} kg; identified {fit.m_v:.6g} kg "
            f"(95 %: [{lo:.6g}, {hi:.6g}]), m_w {fit.m_w:.6g} kg m^2"
        )
        for k, row in res["rows"].items():
            print(
                f"  {k:>10}: nominal m_v = {row['m_v']:.4g} kg, rms pose error "
                f"{row['rms_pos_error']:.5f} m, off the true-model run by {row['deviation']:.2e} m"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
