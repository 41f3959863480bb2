"""Golden traces: per-signal SHA-256 of runs recorded by the code before the controller
protocol (issue 8) existed, so the default controller can be checked bit-identical to the loop
it replaced. ``python tests/golden_cases.py`` regenerates ``tests/golden/traces.json``: do that
only on purpose (the point of the file is that the old code wrote it, at commit 585625d).

MuJoCo results are bit-reproducible for one build on one kind of CPU; the file was written on
the project's CI machine kind (x86_64, mujoco 4.0.1).
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).parent / "golden" / "traces.json"
# The signals runs recorded before the change (trace.BASE_SIGNALS etc. at 585625d).
OLD_BASE = (
    "t",
    "x",
    "y",
    "theta",
    "v",
    "omega",
    "v_ref",
    "omega_ref",
    "e_v",
    "de_v",
    "e_w",
    "de_w",
    "tau_v",
    "tau_w",
    "tau_r",
    "tau_l",
    "d_v",
    "d_w",
    "delta_v",
    "delta_w",
    "delta_hat_v",
    "delta_hat_w",
)
OLD_TRAJECTORY = ("x_r", "y_r", "theta_r", "x_e", "y_e", "theta_e")
OLD_NOISE = ("v_meas", "omega_meas")
OLD_MUJOCO = (
    "wheel_speed_r",
    "wheel_speed_l",
    "v_body",
    "omega_body",
    "v_lat",
    "z",
    "v_enc",
    "omega_enc",
    "slip_v",
    "slip_w",
)
DURATION = 6.0  # [s]: past paper-ramp's slide-out on MuJoCo (t ~ 4.5 s) and the payload event


def cases():
    """``{case: (scenario, plant)}``: every preset and study scenario on both plants, and
    variants that take the other paths through the loop (observers, law, noise,
    record_every, encoders)."""
    from wmr import disturbances as D
    from wmr import presets
    from wmr.params import ObserverParams, TrackingParams
    from wmr.scenario import MeasurementNoise, MujocoOptions

    names = [
        "paper-velocity",
        "paper-ramp",
        "paper-circle",
        "tuned-velocity",
        "tuned-ramp",
        "tuned-circle",
        "study-incline",
        "study-low-friction",
        "study-payload",
        "study-step",
        "study-random",
    ]
    base = {n: presets.get(n) for n in names}
    tc = base["tuned-circle"]
    variants = {
        "tuned-circle-tde": replace(tc, observer=ObserverParams(kind="tde")),
        "tuned-circle-eso": replace(tc, observer=ObserverParams(kind="eso")),
        "tuned-circle-none": replace(tc, observer=ObserverParams(kind="none")),
        "tuned-circle-kanayama": replace(
            tc, tracking=TrackingParams(rho=(1.0, 4.0, 2.0), law="kanayama")
        ),
        "tuned-circle-noise-every3": replace(
            tc, record_every=3, noise=MeasurementNoise(v=5e-4, omega=2e-4, seed=3)
        ),
        "tuned-velocity-encoders": replace(
            base["tuned-velocity"],
            mujoco=MujocoOptions(velocity_source="encoders"),
            disturbances=(
                D.Random(channel="v", rms=0.5, seed=2),
                D.Step(channel="omega", amplitude=0.2, time=1.0, end=3.0),
            ),
        ),
    }
    out = {}
    for name, sc in {**base, **variants}.items():
        sc = sc.with_duration(min(DURATION, sc.duration))
        for plant in ("ideal", "mujoco"):
            out[f"{name}/{plant}"] = (sc, plant)
    # the spinning wheels launch the robot off the end of the patch at t = 3.88 s (it flips):
    # the old loop ran on through it, the new one stops there as diverged; before, both agree
    out["study-low-friction-3.8s/mujoco"] = (
        base["study-low-friction"].with_duration(3.8),
        "mujoco",
    )
    return out


def signal_hash(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()


def old_signals(trace) -> tuple[str, ...]:
    names = OLD_BASE
    if "x_e" in trace:
        names += OLD_TRAJECTORY
    if "v_meas" in trace:
        names += OLD_NOISE
    if "v_body" in trace:
        names += OLD_MUJOCO
    return names


def run_case(sc, plant):
    from wmr import loop

    return loop.run(sc, plant, progress=False)


def main() -> int:
    """Regenerate the file (with the code checked out: only ever at the old commit)."""
    table = {}
    for case, (sc, plant) in cases().items():
        tr = run_case(sc, plant)
        table[case] = {k: signal_hash(tr[k]) for k in old_signals(tr)}
        print(case, len(tr), flush=True)
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    sys.exit(main())
