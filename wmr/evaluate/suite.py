"""The benchmark suite of ``wmr evaluate``: a fixed, versioned tuple of :class:`Task`.

Every task is the tuned tracking set-up of the path presets (:func:`base`: the robot's 1.5 N m
motors, the paper's disturbance ``d_v = 0.1 sin(40 pi t)`` [N], ``d_w = 0.15 cos(20 pi t)``
[N m], a start beside the reference, ``E_p(0) = (0.3, -0.2, 0.1)`` [m, m, rad], at the
reference's speeds) along one reference, with at most one condition added. A contestant
(:mod:`wmr.evaluate.contestants`) then replaces the controller; nothing else changes.

* the four references (``circle``, ``lemniscate``, ``sine``, ``spline``) on both plants;
* on the lemniscate, both plants: ``step`` (steps of 10 N on v and 0.5 N m on omega),
  ``payload-drop`` (a 3 kg payload the controller's model includes, taken off mid-run),
  ``noise`` (white measurement noise on v and omega), ``delay`` (a 20 ms sensor delay) and
  ``mismatch`` (the controller's model 40 % lighter than the robot in both channels);
* on the sine, MuJoCo only (contact physics): ``slope`` (an 8 deg ramp with a long flat top
  across the path) and ``slippery`` (a mu = 0.15 patch across the path, the DC motors of
  study-low-friction).

Condition times are fractions of the task's duration, so that ``--quick`` (every duration
times :data:`QUICK_SCALE`) keeps them inside the run. Every path stays inside the arena's
floor with a margin (tests/test_evaluate.py checks it).

**Versioning.** :data:`SUITE_VERSION` names the task list; :func:`digest` hashes each task's
scenario, written as TOML (:func:`wmr.scenario.dumps`), with its plants. :data:`DIGESTS`
records the digest of each version: a change to any task changes the digest, and the test
that compares the two fails until the version is bumped and its digest recorded.
"""

from __future__ import annotations

import fnmatch
import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from wmr.actuators import DC_MOTOR
from wmr.errors import ConfigError
from wmr.model import ArenaSpec, FrictionPatch, Incline, RobotSpec
from wmr.scenario import MeasurementNoise, PayloadEvent, Scenario
from wmr.scenario import disturbances as D
from wmr.scenario.paths import LemniscateReference, SineReference
from wmr.scenario.presets import PATH_POSE_ERROR, tuned_path
from wmr.scenario.references import CircleReference
from wmr.scenario.sensors import SensorSpec
from wmr.scenario.spline_paths import SplineReference
from wmr.scenario.types import NominalModel

#: The version of the task list below (bump it, and record its digest, on any change).
SUITE_VERSION = "2"
PLANTS = ("ideal", "mujoco")
#: ``--quick``: every task's duration times this (checks and tests, not a benchmark).
QUICK_SCALE = 0.1

#: The references, each with its duration [s]: about one lap, wave or pass, within the floor.
REFERENCES: dict[str, tuple[Callable[[], object], float]] = {
    # radius 2 m at 1 m/s: 1.2 laps
    "circle": (lambda: CircleReference(v=1.0, omega=0.5), 15.0),
    # a = 2 m, one figure-eight in 30 s: path speed up to 0.6 m/s, both turning directions
    "lemniscate": (lambda: LemniscateReference(a=2.0, period=30.0), 30.0),
    # one wave of 1 m amplitude over 8 m at 0.5 m/s along x
    "sine": (lambda: SineReference(amplitude=1.0, wavelength=8.0, vx=0.5), 16.0),
    # from rest to rest through 4 waypoints: 22.2 s of profile, 1.8 s standing still (v1 started
    # at 0.2 m/s, when the baselines' kinematic LQR could not start at rest)
    "spline": (
        lambda: SplineReference(
            waypoints=((-6.0, -3.0), (-2.0, 2.0), (2.0, -2.0), (6.0, 3.0)),
            v_max=1.0,
            a_max=0.5,
            a_lat_max=0.5,
            v_start=0.0,
        ),
        24.0,
    ),
}


def base(reference: str, scale: float = 1.0) -> Scenario:
    """The tuned tracking scenario along ``reference`` (a key of :data:`REFERENCES`), its
    duration times ``scale``: as the path presets (:data:`wmr.scenario.presets.PATH_PRESETS`)."""
    make, duration = REFERENCES[reference]
    return tuned_path(
        reference,
        make(),
        duration * scale,
        f"{reference}: tuned gains, saturation-aware paper controller, 1.5 N m motors, the "
        f"paper's disturbance, E_p(0) = {list(PATH_POSE_ERROR)}",
    )


@dataclass(frozen=True)
class Task:
    """One task: ``condition`` applied to the base scenario along ``reference``.

    Attributes:
        name: The task's name in the table.
        reference: A key of :data:`REFERENCES`.
        plants: The plants it runs on (a physical condition exists on MuJoCo only).
        what: One line for the docs and the table.
        condition: ``base -> scenario`` (the identity for the plain references).
    """

    name: str
    reference: str
    plants: tuple[str, ...]
    what: str
    condition: Callable[[Scenario], Scenario] | None = None

    def __post_init__(self) -> None:
        if self.reference not in REFERENCES:
            raise ConfigError(
                f"task.reference: {self.reference!r} is not one of {', '.join(REFERENCES)}"
            )
        if not self.plants or any(p not in PLANTS for p in self.plants):
            raise ConfigError(f"task.plants: expected some of {PLANTS}, got {self.plants!r}")

    def scenario(self, scale: float = 1.0) -> Scenario:
        """The task's scenario (plant-independent), durations times ``scale``."""
        sc = base(self.reference, scale)
        if self.condition is not None:
            sc = self.condition(sc)
        return replace(sc, name=self.name, description=self.what)


def _step(sc: Scenario) -> Scenario:
    t = sc.duration
    return replace(
        sc,
        disturbances=sc.disturbances
        + (
            D.Step(channel="v", amplitude=10.0, time=0.3 * t),
            D.Step(channel="omega", amplitude=0.5, time=0.6 * t),
        ),
    )


PAYLOAD_MASS = 3.0  # [kg] carried from the start (the controller's model includes it)


def _payload_drop(sc: Scenario) -> Scenario:
    return replace(
        sc,
        robot=RobotSpec(payload_mass=PAYLOAD_MASS),
        events=(PayloadEvent(time=0.5 * sc.duration, mass=-PAYLOAD_MASS),),
    )


def _noise(sc: Scenario) -> Scenario:
    # about 10x the disturbance's velocity ripple: noise the velocity loop must not amplify
    return replace(sc, noise=MeasurementNoise(v=0.02, omega=0.05, seed=1))


def _delay(sc: Scenario) -> Scenario:
    return replace(sc, sensors=SensorSpec(delay=0.02))  # 20 control steps


#: The robot's reduced inertias (wmr.plants.nominal_robot of the default RobotSpec: 9 kg,
#: 5 kg m^2; tests/test_evaluate.py checks them) and the mismatch's nominal/true ratio.
TRUE_INERTIA = (9.0, 5.0)
MISMATCH_RATIO = 0.6


def _mismatch(sc: Scenario) -> Scenario:
    m_v, m_w = (MISMATCH_RATIO * m for m in TRUE_INERTIA)
    return replace(sc, nominal=NominalModel(m_v=m_v, m_w=m_w))


#: The ramp of ``slope``: 8 deg, 2.5 m of slope from x = 2 m, a flat top to x = 2 + 2.48 + 4.5
#: = 8.98 m (the sine ends at x = 8 m), 6 m wide (the sine swings 1 m either side).
SLOPE = Incline(angle_deg=8.0, start=2.0, length=2.5, width=6.0, top_length=4.5)
#: The patch of ``slippery``: mu = 0.15 (the tyres' 1.0 elsewhere) on x in [3, 5] m, the
#: whole of the sine's swing across.
PATCH = FrictionPatch(x0=3.0, x1=5.0, y0=-2.0, y1=2.0, mu=0.15)


def _slope(sc: Scenario) -> Scenario:
    return replace(sc, arena=ArenaSpec(incline=SLOPE))


def _slippery(sc: Scenario) -> Scenario:
    # the DC motor (study-low-friction's): a wheel that loses its grip spins up to its no-load
    # speed, not to the thousands of rad/s a torque source would drive it to
    return replace(sc, arena=ArenaSpec(low_friction_patch=PATCH), actuator=DC_MOTOR)


SUITE: tuple[Task, ...] = (
    Task("circle", "circle", PLANTS, "circle of radius 2 m at 1 m/s, 1.2 laps"),
    Task("lemniscate", "lemniscate", PLANTS, "figure-eight, a = 2 m, 30 s a lap, one lap"),
    Task("sine", "sine", PLANTS, "sine of 1 m amplitude, 8 m wavelength, 0.5 m/s along x"),
    Task(
        "spline",
        "spline",
        PLANTS,
        "spline through 4 waypoints, from rest to rest, v <= 1 m/s",
    ),
    Task(
        "step",
        "lemniscate",
        PLANTS,
        "lemniscate; steps d_v = 10 N at 0.3 T and d_w = 0.5 N m at 0.6 T",
        _step,
    ),
    Task(
        "payload-drop",
        "lemniscate",
        PLANTS,
        f"lemniscate carrying {PAYLOAD_MASS:g} kg, removed at 0.5 T (the model keeps it)",
        _payload_drop,
    ),
    Task(
        "noise",
        "lemniscate",
        PLANTS,
        "lemniscate; white noise of 0.02 m/s on v and 0.05 rad/s on omega",
        _noise,
    ),
    Task("delay", "lemniscate", PLANTS, "lemniscate; every measurement 20 ms late", _delay),
    Task(
        "mismatch",
        "lemniscate",
        PLANTS,
        f"lemniscate; the controller's m_v, m_w {MISMATCH_RATIO:g} x the robot's",
        _mismatch,
    ),
    Task("slope", "sine", ("mujoco",), "sine across an 8 deg ramp (MuJoCo only)", _slope),
    Task(
        "slippery",
        "sine",
        ("mujoco",),
        "sine across a mu = 0.15 patch, DC motors (MuJoCo only)",
        _slippery,
    ),
)
SUITES: dict[str, tuple[Task, ...]] = {"standard": SUITE}

#: :func:`digest` of each version of the standard suite (tests/test_evaluate.py).
#: v2: the spline from rest (v1's started at 0.2 m/s), once the baselines' kinematic LQR was
#: gain-scheduled.
DIGESTS = {
    "1": "7e4d80df51691874cc9bb6939af66bd0ec57ebd4196c994b6e7a50e9f24229ef",
    "2": "cabfb8bac5b2e831b9b00acc554cab036dc433718ada8118283846711dd524fd",
}


def digest(tasks: Sequence[Task] = SUITE) -> str:
    """SHA-256 of the tasks: each one's name, plants and scenario as TOML, in order."""
    from wmr.scenario import dumps

    h = hashlib.sha256()
    for task in tasks:
        h.update(f"[{task.name} {','.join(task.plants)}]\n".encode())
        h.update(dumps(task.scenario()).encode())
    return h.hexdigest()


def select(suite: str = "standard", patterns: str | None = None) -> tuple[Task, ...]:
    """The tasks of ``suite`` whose names match one of the comma-separated glob
    ``patterns`` (all when None); ConfigError naming the suite or a pattern that matches
    nothing."""
    if suite not in SUITES:
        raise ConfigError(f"suite: {suite!r} is not one of {', '.join(map(repr, SUITES))}")
    tasks = SUITES[suite]
    if patterns is None:
        return tasks
    pats = [p.strip() for p in patterns.split(",") if p.strip()]
    if not pats:
        raise ConfigError("tasks: expected comma-separated task names or patterns")
    names = [t.name for t in tasks]
    for p in pats:
        if not fnmatch.filter(names, p):
            raise ConfigError(f"tasks: {p!r} matches no task; tasks: {', '.join(names)}")
    return tuple(t for t in tasks if any(fnmatch.fnmatchcase(t.name, p) for p in pats))


def markdown(tasks: Sequence[Task] = SUITE, scale: float = 1.0) -> str:
    """tasks.md: the tasks as a Markdown table (name, reference, plants, duration [s], what)."""
    from wmr.outputs.report import md_table

    rows = [
        [t.name, t.reference, ", ".join(t.plants), f"{t.scenario(scale).duration:g}", t.what]
        for t in tasks
    ]
    head = ["task", "reference", "plants", "duration [s]", "what"]
    return "\n".join(md_table(head, rows)) + "\n"
