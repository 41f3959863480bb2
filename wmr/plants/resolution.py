"""Whether the MuJoCo plant's physics step resolves a scenario's DC motor: the wheel's back-EMF
time constant ``J_w R_w / (k_t k_e G^2)`` against the physics timestep, and the integrators that
take the motor's damping into their implicit step. A motor the step cannot resolve is refused
with a one-line ConfigError naming the fields and the timestep that would do (issue 20: the
plants silently disagreed). Needs no MuJoCo import: a batch or a sweep checks every run with
:func:`check_scenario` before anything runs."""

from __future__ import annotations

import math

from wmr.actuators import ActuatorSpec
from wmr.errors import ConfigError

#: The shortest back-EMF time constant of a wheel, ``J_w R_w / (k_t k_e G^2)`` [s], that the
#: MuJoCo plant runs at any timestep. Below it the motor holds the wheel as a speed source
#: against the compliant tyre contact (``robot.tyre_timeconst``), and MuJoCo's motion stays
#: away from the ideal plant's rigid rolling however fine the step (measured, paper-velocity
#: over 0.05 s: gear ratio 1e3, 0.54 us, 10 % off, and faster than the motor's no-load speed,
#: at one physics step per time constant, 1850 per control step).
MIN_WHEEL_TIME_CONSTANT = 1e-6

#: The integrators with the actuators' velocity derivative in the implicit step (the others
#: integrate a DC motor's damping explicitly: unstable past two steps per time constant).
IMPLICIT = ("mjINT_IMPLICIT", "mjINT_IMPLICITFAST")


def check_integrator(spec: ActuatorSpec, integrator: str) -> None:
    """ConfigError (one line) if the DC motor ``spec`` runs under MuJoCo's ``integrator`` (its
    mjtIntegrator name) that integrates the motor's damping explicitly (:data:`IMPLICIT`)."""
    if spec.kind == "dc" and integrator not in IMPLICIT:
        raise ConfigError(
            f"actuator.kind: the DC motor needs MuJoCo's implicit or implicitfast "
            f"integrator (robot.xml's), the model has {integrator}, which integrates its "
            f"damping explicitly"
        )


def check_resolved(
    spec: ActuatorSpec, wheel_inertia: float, control_dt: float, timestep: float
) -> None:
    """ConfigError (one line) if the physics ``timestep`` [s] cannot resolve the DC motor
    ``spec`` on wheels of spin inertia ``wheel_inertia`` [kg m^2] (the wheel joint's diagonal
    of the mass matrix, ``dof_M0``): the shortest time constant of the actuated dynamics is
    the wheel's own, ``J_w / (c k_e G)`` (:meth:`ActuatorSpec.wheel_time_constant`; at that
    scale the tyre contact's compliance decouples the wheel from the chassis, whose channel
    constant ``m_v r^2 / (2 c k_e G)`` is ~36x longer), and it must span one physics step.

    MuJoCo's implicitfast (robot.xml) takes the ``dcmotor``'s velocity derivative into its
    implicit step, so a stiff motor never blows up; it is then backward Euler on the damping,
    and the wheel carries its error into the motion through the contacts. Measured final-speed
    disagreement with the ideal plant (paper-velocity, 0.2 s): 0.055 % at the default motor
    (3.8 ms), 0.18 % at one step per time constant (R_w = 0.3 Ohm), 0.69 % at R_w = 1e-3 Ohm
    with one step per time constant (267 per control step), 2.2 % at 0.28 steps, 13 % at
    0.004 (issue 20's R_w = 1e-3 Ohm at 1 ms). The message names the motor fields, the time
    constant, the timestep, and the ``mujoco.timestep`` (a divisor of ``control_dt`` [s]) or
    field change that would do; below :data:`MIN_WHEEL_TIME_CONSTANT` no timestep does.
    Nothing for the torque source (no time constant)."""
    if spec.kind != "dc":
        return
    tau = spec.wheel_time_constant(wheel_inertia)
    fields = spec.stiff_fields()
    fix = " or ".join(f"{'raise' if f == 'actuator.resistance' else 'lower'} {f}" for f in fields)
    what = (
        f"{', '.join(fields)}: the DC motor's back-EMF time constant on the wheel, "
        f"J_w R_w / (k_t k_e G^2) = {tau:.3g} s,"
    )
    if not tau >= MIN_WHEEL_TIME_CONSTANT:
        raise ConfigError(
            f"{what} is below the {MIN_WHEEL_TIME_CONSTANT:g} s that the MuJoCo plant resolves "
            f"at any timestep (its tyre contacts then part from rolling; the ideal plant "
            f"integrates it exactly); {fix}"
        )
    if timestep <= tau:
        return
    # the largest divisor of control_dt that passes the test above, exactly as written
    n = max(1, math.ceil(control_dt / tau))
    while control_dt / n > tau:
        n += 1
    raise ConfigError(
        f"{what} is shorter than MuJoCo's physics step of {timestep:g} s, which cannot resolve "
        f"it (the ideal plant integrates it exactly); set mujoco.timestep to control_dt / {n} "
        f"= {control_dt / n!r} s or less, or {fix}"
    )


def check_scenario(scenario) -> None:
    """:func:`check_resolved` for ``scenario`` as :meth:`MujocoPlant.from_scenario` builds it
    (its robot's wheels, ``mujoco.timestep`` or robot.xml's), without compiling a scene: the
    check a batch or a sweep makes of every run before anything runs or is written."""
    if scenario.actuator.kind != "dc":
        return
    from wmr.model.robot import TIMESTEP

    h = scenario.mujoco.timestep
    check_resolved(
        scenario.actuator,
        scenario.robot.wheel_spin_inertia,
        scenario.control_dt,
        TIMESTEP if h is None else h,
    )
