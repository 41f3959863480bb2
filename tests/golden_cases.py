"""Golden traces: runs recorded by the code before the controller protocol (issue 8) existed,
so that every refactor since is held to account against the loop it replaced.

Two files in ``tests/golden/``:

- ``traces.json``: per-signal SHA-256 of the full traces, written by the old code at commit
  585625d on the machine that recorded them. Bit-identity is a property of one build on one
  machine (``scipy.linalg.expm`` and MuJoCo may round differently on another CPU), so no test
  compares these hashes; they are the provenance of the arrays below.
- ``traces.npz``: the signals themselves, every ``STRIDE``-th sample and the last one, which the
  tests compare with a tolerance (``tests/test_golden.py``). ``provenance.json`` says which
  machine, versions and commit wrote them, and for each case whether the full trace the arrays
  were taken from matched ``traces.json`` bit for bit there (so the arrays are the old code's).

``python tests/golden_cases.py`` writes ``traces.npz`` and ``provenance.json`` from the checked
out code; it refuses to replace existing files without ``--force``: regenerate only on purpose,
after a change whose effect on every trace was understood.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import math
import platform
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from wmr.actuators import ActuatorSpec

GOLDEN = Path(__file__).parent / "golden" / "traces.json"
ARRAYS = GOLDEN.with_name("traces.npz")
PROVENANCE = GOLDEN.with_name("provenance.json")
# Every 20th sample (20 ms at the usual 1 kHz recording): a change in the loop moves a signal
# over many control periods (the slowest closed-loop pole is far below 50 Hz), so the kept
# samples see it; the full traces would be 33 MB compressed, these 2 MB.
STRIDE = 20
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


# The actuator each plant had before the shared actuator existed.
OLD_ACTUATOR = {
    "ideal": ActuatorSpec(torque_limit=math.inf),
    "mujoco": ActuatorSpec(torque_limit=1.5),
}
# The wheels spinning at ~6,000 rad/s launch the robot at the end of the patch; it tips over
# at t = 3.877 s. The old loop ran on through the flip; the new one stops there (diverged).
# Its first 3.8 s are the golden case "study-low-friction-3.8s/mujoco".
DIVERGES_NOW = {"study-low-friction/mujoco": (3.8, "tipped over")}


def as_before(sc, plant: str):
    """``sc`` with what the code before the change had: each plant's old actuator, and eq. 22
    as the paper writes it (the presets may since run the saturation-aware controller)."""
    return replace(
        sc, actuator=OLD_ACTUATOR[plant], controller=replace(sc.controller, anti_windup="none")
    )


def cases():
    """``{case: (scenario, plant)}``: every preset and study scenario on both plants, and
    variants that take the other paths through the loop (observers, law, noise,
    record_every, encoders)."""
    from wmr.scenario import MeasurementNoise, MujocoOptions, presets
    from wmr.scenario import disturbances as D
    from wmr.scenario.params import ObserverParams, TrackingParams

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


def key(case: str, signal: str) -> str:
    """The name of one signal of one case in ``traces.npz`` (npz member names are file names)."""
    return f"{case.replace('/', '@')}:{signal}"


def kept(a: np.ndarray) -> np.ndarray:
    """The samples of a full signal that ``traces.npz`` keeps."""
    return np.concatenate([a[::STRIDE], a[-1:]])


def old_actuator_runs():
    """``{case: trace}`` of every case that completes, with the actuators and eq. 22 of the code
    that wrote ``traces.json`` (``tests/test_golden.py`` defines them)."""
    return {
        case: run_case(as_before(sc, plant), plant)
        for case, (sc, plant) in cases().items()
        if case not in DIVERGES_NOW
    }


def _git_commit() -> str:
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True
    )
    dirty = subprocess.run(
        ["git", "-C", str(root), "status", "--porcelain", "--", "wmr", "models"],
        capture_output=True,
        text=True,
    ).stdout.strip()
    return out.stdout.strip() + (" (with uncommitted changes)" if dirty else "")


def main(argv=None) -> int:
    """Write ``traces.npz`` and ``provenance.json`` from the checked-out code."""
    args = argparse.ArgumentParser(description=main.__doc__)
    args.add_argument("--force", action="store_true", help="replace existing files")
    force = args.parse_args(argv).force
    if not force and (ARRAYS.exists() or PROVENANCE.exists()):
        print(f"{ARRAYS.name} exists: pass --force to replace it", file=sys.stderr)
        return 2
    import mujoco
    import scipy

    gold = json.loads(GOLDEN.read_text())
    arrays, verified = {}, {}
    for case, tr in sorted(old_actuator_runs().items()):
        names = old_signals(tr)
        verified[case] = all(signal_hash(tr[k]) == gold[case][k] for k in names)
        arrays.update({key(case, k): kept(np.asarray(tr[k], dtype=np.float64)) for k in names})
        print(case, len(tr), "matches traces.json" if verified[case] else "differs", flush=True)
    np.savez_compressed(ARRAYS, **arrays)
    cpu = (
        next(
            (
                ln.split(":", 1)[1].strip()
                for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")
            ),
            platform.processor(),
        )
        if Path("/proc/cpuinfo").exists()
        else platform.processor()
    )
    meta = {
        "written": datetime.date.today().isoformat(),
        "commit": _git_commit(),
        "machine": f"{platform.machine()}, {cpu}",
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "mujoco": mujoco.__version__,
        },
        "stride": STRIDE,
        "matches_traces_json": verified,
    }
    PROVENANCE.write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.exit(main())
