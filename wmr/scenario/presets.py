"""Named scenarios: the paper's three simulations (docs/design.md "The paper's simulations") and
tuned variants.

The paper gives no durations, control rate or integrator. We use a 1 kHz control rate, exact
(ZOH) integration of the ideal model, and durations long enough to show each loop settle or
fail to: see docs/scenarios.md "Presets".
"""

from __future__ import annotations

import math
from dataclasses import replace

from wmr.actuators import DC_MOTOR, ActuatorSpec
from wmr.errors import ConfigError
from wmr.scenario import InitialState, Scenario
from wmr.scenario.disturbances import Sinusoid
from wmr.scenario.params import SATURATION_AWARE, Gains, ObserverParams, TrackingParams
from wmr.scenario.paths import LemniscateReference, SineReference
from wmr.scenario.references import CircleReference, VelocityReference
from wmr.scenario.spline_paths import SplineReference
from wmr.scenario.tuning import TUNED_GAINS, TUNED_OBSERVER

# d_v = 0.1 sin(40 pi t) [N], d_w = 0.15 cos(20 pi t) [N m] (paper Section 4.2).
PAPER_DISTURBANCE = (
    Sinusoid(channel="v", amplitude=0.1, frequency_hz=20.0, phase_deg=0.0),
    Sinusoid(channel="omega", amplitude=0.15, frequency_hz=10.0, phase_deg=90.0),
)
PAPER_VELOCITY_GAINS = Gains(kp=(3.5, 3.5), kd=(0.6, 0.6))
PAPER_VELOCITY_OBSERVER = ObserverParams(kind="dob", gamma=(8.0, 8.0), mu=(6.0, 6.0), nu=(4.0, 4.0))
PAPER_CIRCLE_GAINS = Gains(kp=(1.0, 1.0), kd=(0.6, 0.6))
PAPER_CIRCLE_OBSERVER = ObserverParams(kind="dob", gamma=(5.0, 5.0), mu=(4.0, 4.0), nu=(0.55, 0.55))
# The paper's model (12)-(13) has no actuator: its torques are applied whatever they are. The
# paper presets keep that on both plants (an unlimited torque source), so that the ideal model
# is the paper's and the two plants differ only by their physics, not by a motor limit.
PAPER_ACTUATOR = ActuatorSpec(kind="torque", torque_limit=math.inf)
# The MJCF robot's motors (models/README.md): 1.5 N m per wheel, 2/3 of the traction limit.
# The tuned presets keep them (a torque source: the tuned loops stay within 1.3 N m, and only
# tuned-ramp's slide-out makes them clip); the DC motor (wmr.actuators.DC_MOTOR, the same
# 1.5 N m clamp with a torque that falls with speed) is study-low-friction's, where a wheel
# that loses its grip would otherwise spin up to thousands of rad/s.
ROBOT_ACTUATOR = ActuatorSpec(kind="torque", torque_limit=1.5)
ROBOT_DC_MOTOR = DC_MOTOR
# The tuned presets run the saturation-aware controller (wmr.control.anti_windup): bit-identical to
# eq. 22 while no wheel torque is limited, and it survives the motors clipping
# (docs/actuators.md). The paper presets keep eq. 22 exactly (anti_windup = "none").
TUNED_CONTROLLER = SATURATION_AWARE
# rho is not given in the paper. rho1 = 1 m/s bounds the x_e correction of eq. 34 to half of
# v_r = 2 m/s, rho3 = 1 rad/s the heading correction of eq. 35 to omega_r; rho2 = 1 weights
# log(1 + x_e^2 + y_e^2) like th_e^2 in V3 (eq. 36).
PAPER_RHO = (1.0, 1.0, 1.0)

# The tuned presets' gains and observer, TUNED_GAINS and TUNED_OBSERVER, are in wmr.scenario.tuning
# (the studies share them) and re-exported here.


def _paper_velocity() -> Scenario:
    return Scenario(
        name="paper-velocity",
        mode="velocity",
        duration=60.0,
        description="Paper Section 4.2, Figs 2-3: constant v_d = 2 m/s, omega_d = 1 rad/s.",
        reference=VelocityReference(v=2.0, omega=1.0),
        initial=InitialState(v=0.1, omega=0.0),
        gains=PAPER_VELOCITY_GAINS,
        observer=PAPER_VELOCITY_OBSERVER,
        disturbances=PAPER_DISTURBANCE,
        actuator=PAPER_ACTUATOR,
    )


def _paper_ramp() -> Scenario:
    return Scenario(
        name="paper-ramp",
        mode="velocity",
        duration=10.0,
        description="Paper Section 4.2, Figs 4-5: ramps v_d = t m/s, omega_d = 0.5 t rad/s.",
        reference=VelocityReference(v=0.0, omega=0.0, v_rate=1.0, omega_rate=0.5),
        initial=InitialState(v=0.1, omega=0.0),
        gains=PAPER_VELOCITY_GAINS,
        observer=PAPER_VELOCITY_OBSERVER,
        disturbances=PAPER_DISTURBANCE,
        actuator=PAPER_ACTUATOR,
    )


def _paper_circle() -> Scenario:
    return Scenario(
        name="paper-circle",
        mode="trajectory",
        duration=60.0,
        description="Paper Section 5.3, Figs 6-8: circle v_r = 2 m/s, omega_r = 1 rad/s, "
        "E_p(0) = [2, 1, 0.5].",
        reference=CircleReference(v=2.0, omega=1.0),
        initial=InitialState(v=0.0, omega=0.0, pose_error=(2.0, 1.0, 0.5)),
        gains=PAPER_CIRCLE_GAINS,
        observer=PAPER_CIRCLE_OBSERVER,
        tracking=TrackingParams(rho=PAPER_RHO),
        disturbances=PAPER_DISTURBANCE,
        actuator=PAPER_ACTUATOR,
    )


def _tuned(base: Scenario, name: str, **changes) -> Scenario:
    return replace(
        base,
        name=name,
        gains=TUNED_GAINS,
        observer=TUNED_OBSERVER,
        actuator=ROBOT_ACTUATOR,
        controller=TUNED_CONTROLLER,
        description=f"{base.name} with well-damped gains (wn = 0.8, 0.6 rad/s, "
        f"zeta = 0.7), gamma = 20 rad/s and the saturation-aware "
        f"controller (back-calculation).",
        **changes,
    )


# The references beyond the circle (wmr.scenario.paths) at walking pace, so that the 1.5 N m motors
# never clip: path speeds up to 0.6 m/s (lemniscate), 0.87 m/s (sine), 1 m/s (spline).
# rho1 = 0.5 m/s bounds the x_e correction to about the path speed; rho2, rho3 as the circle's.
PATH_RHO = (0.5, 1.0, 1.0)
PATH_POSE_ERROR = (0.3, -0.2, 0.1)  # [m, m, rad]: a start beside the reference


def tuned_path(name: str, reference, duration: float, description: str) -> Scenario:
    """The tuned tracking set-up along ``reference`` for ``duration`` [s]: the tuned gains and
    observer, the saturation-aware controller, the robot's 1.5 N m motors, the paper's
    disturbance, a start at the reference's speeds (the spline's: at rest) with the pose error
    PATH_POSE_ERROR. The path presets and the tasks of ``wmr evaluate`` (wmr.evaluate.suite)."""
    _, _, _, v_r, w_r, _, _ = reference.state(0.0)
    return Scenario(
        name=name,
        mode="trajectory",
        duration=duration,
        description=description,
        reference=reference,
        initial=InitialState(v=v_r, omega=w_r, pose_error=PATH_POSE_ERROR),
        gains=TUNED_GAINS,
        observer=TUNED_OBSERVER,
        tracking=TrackingParams(rho=PATH_RHO),
        disturbances=PAPER_DISTURBANCE,
        actuator=ROBOT_ACTUATOR,
        controller=TUNED_CONTROLLER,
    )


def _tuned_path(name: str, reference, duration: float, what: str) -> Scenario:
    return tuned_path(
        name,
        reference,
        duration,
        f"{what}; tuned gains, saturation-aware controller, 1.5 N m motors, "
        f"E_p(0) = {list(PATH_POSE_ERROR)}.",
    )


def _build() -> dict[str, Scenario]:
    pv, pr, pc = _paper_velocity(), _paper_ramp(), _paper_circle()
    return {
        "paper-velocity": pv,
        "paper-ramp": pr,
        "paper-circle": pc,
        "tuned-velocity": _tuned(pv, "tuned-velocity", duration=20.0),
        "tuned-ramp": _tuned(pr, "tuned-ramp"),
        # Starts moving at the reference speeds (the paper's circle starts from rest, which
        # asks for more torque than the motors have); same initial pose error.
        "tuned-circle": _tuned(
            pc,
            "tuned-circle",
            duration=60.0,
            initial=InitialState(v=2.0, omega=1.0, pose_error=(2.0, 1.0, 0.5)),
        ),
        "tuned-lemniscate": _tuned_path(
            "tuned-lemniscate",
            LemniscateReference(a=2.0, period=30.0),
            60.0,
            "Figure-eight (lemniscate of Gerono, a = 2 m, 30 s a lap), two laps",
        ),
        "tuned-sine": _tuned_path(
            "tuned-sine",
            SineReference(amplitude=1.0, wavelength=8.0, vx=0.5),
            48.0,
            "Sine y = 1 m sin(2 pi x / 8 m) at vx = 0.5 m/s, three waves",
        ),
        "tuned-spline": _tuned_path(
            "tuned-spline",
            SplineReference(
                waypoints=((0.0, 0.0), (4.0, 2.0), (8.0, -2.0), (12.0, 0.0), (12.0, 4.0)),
                v_max=1.0,
                a_max=0.5,
                a_lat_max=0.5,
            ),
            40.0,
            "Spline through 5 waypoints under v_max = 1 m/s, a_max = a_lat_max = 0.5 m/s^2, "
            "from and to rest",
        ),
    }


PRESETS: dict[str, Scenario] = _build()
PAPER_PRESETS = ("paper-velocity", "paper-ramp", "paper-circle")
TUNED_PRESETS = ("tuned-velocity", "tuned-ramp", "tuned-circle")
#: The tracking presets along the references of wmr.scenario.paths (tuned, 1.5 N m motors).
PATH_PRESETS = ("tuned-lemniscate", "tuned-sine", "tuned-spline")


def catalog() -> dict[str, Scenario]:
    """Every named scenario: the presets above, the study scenarios of :mod:`wmr.studies`
    (``study-incline``, ``study-payload``, ...) and the excitations of :mod:`wmr.identify`
    (``identify-chirp``, ``identify-prbs``), in that order."""
    # Late: importing the study scenarios is not free (MJCF arena specs), and most users of this
    # module want only the presets. wmr.studies.scenarios does not import this module.
    from wmr.identify.excitation import EXCITATION_SCENARIOS
    from wmr.studies.scenarios import STUDY_SCENARIOS

    return {**PRESETS, **STUDY_SCENARIOS, **EXCITATION_SCENARIOS}


def get(name: str) -> Scenario:
    """The named scenario ``name``; raises ConfigError listing the names otherwise."""
    named = catalog()
    try:
        return named[name]
    except KeyError:
        raise ConfigError(
            f"scenario: unknown preset {name!r}; presets: {', '.join(named)}"
        ) from None
