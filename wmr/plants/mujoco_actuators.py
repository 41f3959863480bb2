"""The wheel actuators of a compiled MuJoCo model made :mod:`wmr.actuators`' model: the torque
source as MuJoCo's ``motor`` (ctrl = torque [N m], its ctrlrange the limit), or MuJoCo's native
``dcmotor`` for the DC motor (ctrl = the driver's voltage [V]). Every field that makes the
actuator one or the other is written, so a model configured as one can be made the other.
Shared by the single plant and the batch."""

from __future__ import annotations

from functools import lru_cache

import mujoco
import numpy as np

from wmr.actuators import ActuatorSpec

#: The compiled-model fields that make a wheel actuator a ``motor`` or a ``dcmotor`` (the rest,
#: its joint transmission, stays).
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


def motor_xml(spec: ActuatorSpec, joint: str = "j") -> str:
    """The MJCF ``<motor>`` element of a torque ``spec`` on ``joint`` (ctrl = torque [N m],
    gear 1; an unlimited spec has no ctrlrange)."""
    if not spec.limited:
        return f'<motor joint="{joint}" gear="1" ctrllimited="false"/>'
    lim = spec.torque_limit
    return f'<motor joint="{joint}" gear="1" ctrllimited="true" ctrlrange="{-lim!r} {lim!r}"/>'


@lru_cache(maxsize=64)
def _compiled_fields(element: str) -> dict:
    # the fields of one actuator element as MuJoCo's own compiler sets them, from a one-joint
    # model: the layout of their parameters is MuJoCo's, not ours. Cached (read-only arrays):
    # a batch configures hundreds of plants with a handful of actuators, ~2 ms a compile
    xml = (
        '<mujoco><worldbody><body><joint name="j" type="hinge"/><geom size="0.1"/></body>'
        f"</worldbody><actuator>{element}</actuator></mujoco>"
    )
    ref = mujoco.MjModel.from_xml_string(xml)
    out = {name: np.array(getattr(ref, name)[0]) for name in DCMOTOR_FIELDS}
    for value in out.values():
        value.flags.writeable = False
    return out


def dcmotor_fields(spec: ActuatorSpec) -> dict:
    """The compiled fields (:data:`DCMOTOR_FIELDS`) of :func:`dcmotor_xml` (a test checks a
    scene configured with them against the same scene compiled with the ``<dcmotor>`` element,
    bit for bit)."""
    return _compiled_fields(dcmotor_xml(spec))


def motor_fields(spec: ActuatorSpec) -> dict:
    """The compiled fields (:data:`DCMOTOR_FIELDS`) of :func:`motor_xml`."""
    return _compiled_fields(motor_xml(spec))


def configure_wheel_actuators(m: mujoco.MjModel, ids, spec: ActuatorSpec) -> None:
    """Make the actuators ``ids`` of the compiled model ``m`` the actuator ``spec``: the fields
    of MuJoCo's ``motor`` (torque: :func:`motor_fields`) or ``dcmotor`` (dc:
    :func:`dcmotor_fields`), whatever the actuators were before."""
    fields = dcmotor_fields(spec) if spec.kind == "dc" else motor_fields(spec)
    for a in ids:
        for name, value in fields.items():
            getattr(m, name)[a] = value
