"""The wheel actuators of a compiled MuJoCo model made :mod:`wmr.actuators`' model: the torque
source's ``motor`` ctrlrange, or MuJoCo's native ``dcmotor`` for the DC motor (ctrl = the
driver's voltage [V]). Shared by the single plant and the batch."""

from __future__ import annotations

import mujoco
import numpy as np

from wmr.actuators import ActuatorSpec

#: The compiled-model fields that make a wheel actuator a ``dcmotor`` (the rest, its joint
#: transmission, stays).
DCMOTOR_FIELDS = (
    "actuator_gaintype",
    "actuator_gainprm",
    "actuator_biastype",
    "actuator_biasprm",
    "actuator_dyntype",
    "actuator_dynprm",
    "actuator_actearly",
    "actuator_ctrlspec",
    "actuator_ctrllimited",
    "actuator_ctrlrange",
    "actuator_forcelimited",
    "actuator_forcerange",
    "actuator_gear",
)


def dcmotor_xml(spec: ActuatorSpec, joint: str = "j", name: str = "m") -> str:
    """The MJCF ``<dcmotor>`` element of a DC ``spec`` on ``joint`` (ctrl = voltage [V]).

    MuJoCo's quasi-static dcmotor applies ``(K / R) (u - K gear qvel)`` at the actuator, with
    one motor constant ``K`` (its ``motorconst = "k_t k_e"`` becomes ``sqrt(k_t k_e)``). The
    wheel torque ``(G k_t / R_w) (u - k_e G w)`` of :mod:`wmr.actuators` is exactly that with
    ``K = k_e`` and ``R = R_w k_e / k_t`` (equal to ``R_w`` when ``k_t = k_e``, the SI identity
    of an ideal motor). The current limit stays in the driver (the same on both plants): no
    ``saturation`` here, which would clip MuJoCo's force within the step as well."""
    ke, kt = spec.back_emf_constant, spec.torque_constant
    return (
        f'<dcmotor name="{name}" joint="{joint}" gear="{spec.gear_ratio!r}" '
        f'motorconst="{ke!r} {ke!r}" resistance="{spec.resistance * ke / kt!r}" '
        f'ctrllimited="true" ctrlrange="{-spec.supply_voltage!r} {spec.supply_voltage!r}"/>'
    )


def dcmotor_fields(spec: ActuatorSpec) -> dict:
    """The compiled fields (:data:`DCMOTOR_FIELDS`) of :func:`dcmotor_xml`, as MuJoCo's own
    compiler sets them: compiled once from a one-joint model, so the layout of the dcmotor's
    parameters is MuJoCo's, not ours (a test checks a scene configured with them against the
    same scene compiled with the ``<dcmotor>`` element, bit for bit)."""
    xml = (
        '<mujoco><worldbody><body><joint name="j" type="hinge"/><geom size="0.1"/></body>'
        f"</worldbody><actuator>{dcmotor_xml(spec)}</actuator></mujoco>"
    )
    ref = mujoco.MjModel.from_xml_string(xml)
    return {name: np.array(getattr(ref, name)[0]) for name in DCMOTOR_FIELDS}


def configure_wheel_actuators(m: mujoco.MjModel, ids, spec: ActuatorSpec) -> None:
    """Make the actuators ``ids`` of the compiled model ``m`` the actuator ``spec``: torque:
    the motors' ctrlrange (unlimited: no ctrlrange); dc: the fields of MuJoCo's ``dcmotor``
    (:func:`dcmotor_fields`)."""
    if spec.kind == "dc":
        fields = dcmotor_fields(spec)
        for a in ids:
            for name, value in fields.items():
                getattr(m, name)[a] = value
        return
    for a in ids:
        m.actuator_ctrllimited[a] = spec.limited
        if spec.limited:
            m.actuator_ctrlrange[a] = (-spec.torque_limit, spec.torque_limit)
