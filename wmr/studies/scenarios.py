"""The named study scenarios (:data:`STUDY_SCENARIOS`) and the straight line every study drives.

**Study scenarios** (:data:`STUDY_SCENARIOS`, usable wherever a preset is, e.g. ``wmr compare
study-incline``): straight-line driving at ``v = 1 m/s`` with the tuned gains
(:data:`wmr.scenario.tuning.TUNED_GAINS`, zeta = 0.7) and the DOB at gamma = 20 rad/s, each facing
one disturbance of an unknown environment. The physical ones (incline, friction patch) exist only
on the MuJoCo plant: on the ideal plant the same scenario runs on a flat, uniform floor.

Every study runs the saturation-aware controller (:data:`wmr.scenario.params.SATURATION_AWARE`:
back-calculation, one factor for both wheels) on the robot's 1.5 N m motors; study-low-friction
has the DC motor (:data:`wmr.actuators.DC_MOTOR`): on the mu = 0.05 patch the wheels lose their
grip, and a torque source would spin them up to thousands of rad/s (the robot is launched off
the patch's edge and tips over, measured: docs/actuators.md); the DC motor's
torque falls to zero at its no-load speed of 80 rad/s.
"""

from __future__ import annotations

from dataclasses import replace

from wmr.actuators import DC_MOTOR
from wmr.model import ArenaSpec, FrictionPatch, Incline
from wmr.scenario import InitialState, PayloadEvent, Scenario
from wmr.scenario import disturbances as D
from wmr.scenario.params import OBSERVER_KINDS, SATURATION_AWARE, ObserverParams
from wmr.scenario.references import VelocityReference
from wmr.scenario.tuning import TUNED_GAINS, TUNED_OBSERVER

STUDY_V = 1.0  # [m/s] straight-line speed of every study: slow enough that no wheel slips
OBSERVERS = ("dob", "none", "tde", "eso")
assert set(OBSERVERS) == set(OBSERVER_KINDS)

# The incline of study-incline: 10 deg, 4 m of slope from x = 1 m, 2.5 m flat top (the top ends
# in a drop at x = 1 + 4 cos(10 deg) + 2.5 = 7.44 m: the 6.5 s run stops at x ~ 6.4 m).
STUDY_INCLINE = Incline(
    angle_deg=10.0, start=1.0, length=4.0, width=2.0, top_length=2.5, fillet_radius=2.0
)
# mu = 0.05 on x in [2, 4] m: ~0.05 x 86 N ~ 4 N of traction, less than the 6 N drag.
STUDY_PATCH = FrictionPatch(x0=2.0, x1=4.0, y0=-1.0, y1=1.0, mu=0.05)


def straight_line(
    name: str,
    duration: float,
    disturbances=(),
    *,
    observer: ObserverParams = TUNED_OBSERVER,
    description: str = "",
    **changes,
) -> Scenario:
    """Straight driving at :data:`STUDY_V` from rest at the reference speed (no start transient),
    tuned gains, DOB gamma = 20 unless ``observer`` says otherwise, the saturation-aware
    controller on the robot's 1.5 N m motors."""
    base = Scenario(
        name=name,
        mode="velocity",
        duration=duration,
        description=description or name,
        reference=VelocityReference(v=STUDY_V, omega=0.0),
        initial=InitialState(v=STUDY_V, omega=0.0),
        gains=TUNED_GAINS,
        observer=observer,
        disturbances=tuple(disturbances),
        controller=SATURATION_AWARE,
    )
    return replace(base, **changes) if changes else base


def _study_scenarios() -> dict[str, Scenario]:
    return {
        "study-incline": straight_line(
            "study-incline",
            6.5,
            arena=ArenaSpec(incline=STUDY_INCLINE),
            description="Straight drive at 1 m/s onto a 10 deg incline (MuJoCo only): the DOB "
            "should settle at m g sin(alpha) on the slope.",
        ),
        "study-low-friction": straight_line(
            "study-low-friction",
            7.0,
            (D.Constant(channel="v", amplitude=6.0),),
            arena=ArenaSpec(low_friction_patch=STUDY_PATCH),
            actuator=DC_MOTOR,
            description="Straight drive at 1 m/s against a 6 N drag across a mu = 0.05 patch "
            "(x in [2, 4] m, MuJoCo only): the tyres slip; DC motors (no-load "
            "speed 80 rad/s).",
        ),
        "study-payload": straight_line(
            "study-payload",
            10.0,
            reference=VelocityReference(v=0.2, v_rate=0.25),
            initial=InitialState(v=0.2),
            events=(PayloadEvent(time=4.0, mass=4.0),),
            description="Velocity ramp 0.2 + 0.25 t m/s; a 4 kg payload is set down at t = 4 s "
            "(the DOB sees 4 kg x 0.25 m/s^2 = 1 N).",
        ),
        "study-step": straight_line(
            "study-step",
            10.0,
            (
                D.Step(channel="v", amplitude=10.0, time=2.0),
                D.Step(channel="omega", amplitude=0.5, time=5.0),
            ),
            description="Straight drive at 1 m/s; steps d_v = 10 N at 2 s, d_w = 0.5 N m at 5 s.",
        ),
        "study-random": straight_line(
            "study-random",
            15.0,
            (
                D.Random(channel="v", rms=5.0, f_min_hz=0.1, f_max_hz=5.0, seed=1),
                D.Random(channel="omega", rms=0.5, f_min_hz=0.1, f_max_hz=5.0, seed=2),
            ),
            description="Straight drive at 1 m/s; band-limited random disturbance 0.1-5 Hz, "
            "5 N and 0.5 N m rms.",
        ),
    }


STUDY_SCENARIOS: dict[str, Scenario] = _study_scenarios()
