"""Scenarios: one frozen description of a run, from a preset or a TOML file.

The module users import. The dataclasses live in :mod:`wmr.scenario.types`, the TOML reader
and writer in :mod:`wmr.scenario.toml`, :func:`override` (fields by dotted key, validated as a
file is) in :mod:`wmr.scenario.overrides`; everything of them is re-exported here.

Schema (docs/scenarios.md "Scenario files"); unknown keys are rejected by name::

    name = "my-run"
    mode = "trajectory"            # "velocity" | "trajectory"
    duration = 20.0                # [s]
    control_dt = 0.001             # [s]
    record_every = 1               # keep every n-th control step in the trace
    [reference]                    # velocity: v, omega, v_rate, omega_rate;
                                   #   trajectory: v, omega, pose0
    [initial]                      # v, omega; pose (velocity mode) or pose_error (trajectory mode)
    [controller]                   # kp, kd ([v, omega]); rho, law (trajectory mode);
                                   # anti_windup, allocation (saturation-aware variants)
    [observer]                     # kind, gamma, mu, nu, eso_bandwidth
    [[disturbance]]                # kind = sinusoid | constant | step | ramp | random, channel, ...
    [robot]                        # wmr.model.RobotSpec fields (both plants: the MJCF is the truth)
    [mujoco]                       # velocity_source = "body" | "encoders", timestep [s]
    [arena]                        # MuJoCo only: floor_size; [arena.incline];
                                   #   [arena.low_friction_patch]
    [noise]                        # measurement noise std on v [m/s], omega [rad/s]; seed
    [sensors]                      # wmr.scenario.sensors.SensorSpec: encoders, gyro, odometry,
    delay [[event]]                      # kind = "payload", time [s], mass [kg]
"""

from __future__ import annotations

import importlib
import pkgutil

# Lazy (PEP 562): the modules of this package import each other's submodules (types imports
# params, the model imports params), so this __init__ must not import them eagerly, or importing
# any one of them would first run the TOML reader, which needs them all. A name is looked up in
# these modules, in order, on first use; the TOML side's private helpers and key tables stay
# reachable here as they were before the split.
_SOURCES = (
    "wmr.scenario.types",
    "wmr.scenario.toml",
    "wmr.scenario.sensors",
    "wmr.scenario.overrides",
)
# `from wmr.scenario import types` asks this module's __getattr__ first: a submodule's name must
# fail here so that Python imports the submodule itself
_SUBMODULES = frozenset(m.name for m in pkgutil.iter_modules(__path__))

__all__ = [
    "EVENT_KINDS",
    "MAX_FILE_BYTES",
    "MAX_RECORDS",
    "MODES",
    "VELOCITY_SOURCES",
    "InitialState",
    "MeasurementNoise",
    "MujocoOptions",
    "NominalModel",
    "PayloadEvent",
    "Scenario",
    "SensorSpec",
    "dumps",
    "from_dict",
    "load",
    "override",
    "to_dict",
]


def __getattr__(name: str):
    if not name.startswith("__") and name not in _SUBMODULES:
        for source in _SOURCES:
            module = importlib.import_module(source)
            if hasattr(module, name):
                value = getattr(module, name)
                globals()[name] = value  # once: later lookups are plain attributes
                return value
    raise AttributeError(f"module 'wmr.scenario' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
