"""Scenarios: one frozen description of a run, from a preset or a TOML file.

The module users import. The dataclasses live in :mod:`wmr.scenario_types`, the TOML reader
and writer in :mod:`wmr.scenario_toml`; everything of both is re-exported here.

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
    [sensors]                      # wmr.sensors.SensorSpec: encoders, gyro, odometry, delay
    [[event]]                      # kind = "payload", time [s], mass [kg]
"""

from __future__ import annotations

# the public names are __all__; the TOML side's private helpers and key tables stay reachable
# here as they were before the split
from wmr.scenario_toml import (  # noqa: F401
    _ACTUATOR_KEYS,
    _ARENA_KEYS,
    _CTRL_KEYS,
    _EVENT_KEYS,
    _INCLINE_KEYS,
    _INIT_KEYS,
    _MOVED,
    _MUJOCO_KEYS,
    _NOISE_KEYS,
    _OBS_KEYS,
    _OBSTACLE_KEYS,
    _PAPER_CTRL_KEYS,
    _PATCH_KEYS,
    _REF_KEYS,
    _ROBOT_KEYS,
    _TOML_ESCAPES,
    _TOP_KEYS,
    MAX_FILE_BYTES,
    _arena_from,
    _changed,
    _controller_from,
    _plugin_path,
    _reject_unknown,
    _table,
    _toml_value,
    dumps,
    from_dict,
    load,
    to_dict,
)
from wmr.scenario_types import (
    EVENT_KINDS,
    MAX_RECORDS,
    MODES,
    VELOCITY_SOURCES,
    InitialState,
    MeasurementNoise,
    MujocoOptions,
    NominalModel,
    PayloadEvent,
    Scenario,
)
from wmr.sensors import SensorSpec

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
    "to_dict",
]
