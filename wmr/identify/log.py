"""The CSV log of a robot run, its importer and the exporter from a :class:`~wmr.trace.Trace`.

**Format** (one file, comma-separated, UTF-8)::

    # wmr-log 1
    # wheel_radius [m] = 0.052
    # half_track [m] = 0.153
    time [s],tau_r [N m],tau_l [N m],wheel_speed_r [rad/s],wheel_speed_l [rad/s],gyro_z [rad/s]
    0,0.6,0.6,0,0,0
    0.001,0.59999,0.59999,0.0012820,0.0012820,0.0000142
    ...

* header lines ``# key [unit] = value`` before the column row: ``wheel_radius [m]`` and
  ``half_track [m]`` (the geometry that maps wheel torques and speeds to the channels; both
  required), ``counts_per_rev`` (required with encoder counts), ``name`` (optional); other
  ``#`` lines are comments;
* columns, each ``name [unit]`` with exactly this unit: ``time [s]`` (strictly increasing, a
  fixed sample period: a step over 1.5 times the median one is a gap); the wheel commands
  ``tau_r [N m], tau_l [N m]`` (the torques the motors applied) or ``u_r [V], u_l [V]``
  (motor voltages); the wheel speeds ``wheel_speed_r [rad/s], wheel_speed_l [rad/s]``
  (positive rolls forward) or ``encoder_r [counts], encoder_l [counts]``; ``gyro_z [rad/s]``
  (yaw rate); optionally the pose ``x [m], y [m], theta [rad]`` (all three or none).

Sample k's commands are held from ``time_k`` to ``time_{k+1}`` (zero-order hold, as the loop
does) and its speeds are measured at ``time_k``. Bad input is one
:class:`~wmr.errors.ConfigError` line naming the column (or header key) and the line of the file.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wmr.errors import ConfigError

MAGIC = "# wmr-log 1"
#: column name -> its unit
UNITS = {
    "time": "s",
    "tau_r": "N m",
    "tau_l": "N m",
    "u_r": "V",
    "u_l": "V",
    "wheel_speed_r": "rad/s",
    "wheel_speed_l": "rad/s",
    "encoder_r": "counts",
    "encoder_l": "counts",
    "gyro_z": "rad/s",
    "x": "m",
    "y": "m",
    "theta": "rad",
}
#: header key -> its unit ("" : none)
HEADER_UNITS = {"wheel_radius": "m", "half_track": "m", "counts_per_rev": "", "name": ""}
#: each group: one of its alternatives (a tuple of columns) must be present
GROUPS = (
    ("wheel commands", (("tau_r", "tau_l"), ("u_r", "u_l"))),
    ("wheel speeds", (("wheel_speed_r", "wheel_speed_l"), ("encoder_r", "encoder_l"))),
)
POSE = ("x", "y", "theta")
MIN_ROWS = 20  # a four-parameter fit per channel with some degrees of freedom left
GAP_FACTOR = 1.5  # a time step over 1.5 median steps is a gap (a lost sample is 2)
_COLUMN = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[([^\]]*)\])?\s*$")
_HEADER = re.compile(r"^#\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[([^\]]*)\])?\s*=\s*(.*?)\s*$")


@dataclass(frozen=True, eq=False)
class RobotLog:
    """A validated log (module docstring); arrays are float64, one value per sample.

    Attributes:
        t: Sample times [s]. wheel_radius, half_track: r and R [m].
        tau_r, tau_l: Applied wheel torques [N m] (None in a voltage log).
        u_r, u_l: Motor voltages [V] (None in a torque log).
        wheel_speed_r, wheel_speed_l: Wheel speeds [rad/s] (from encoder counts: their
            central differences). gyro_z: Yaw rate [rad/s].
        pose: ``(x [m], y [m], theta [rad])`` arrays, or None.
        name: What the log is called (its header, the run's scenario, or the file's stem).
    """

    t: np.ndarray
    tau_r: np.ndarray | None
    tau_l: np.ndarray | None
    u_r: np.ndarray | None
    u_l: np.ndarray | None
    wheel_speed_r: np.ndarray
    wheel_speed_l: np.ndarray
    gyro_z: np.ndarray
    pose: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    wheel_radius: float
    half_track: float
    name: str = "log"

    @property
    def has_torques(self) -> bool:
        return self.tau_r is not None

    @property
    def v(self) -> np.ndarray:
        """Forward velocity of P from the wheel speeds, ``r (w_r + w_l) / 2`` [m/s]."""
        return 0.5 * self.wheel_radius * (self.wheel_speed_r + self.wheel_speed_l)

    @property
    def omega(self) -> np.ndarray:
        """Yaw rate from the gyro [rad/s]."""
        return self.gyro_z

    def channel_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """``(tau_v [N], tau_w [N m])`` from the wheel torques (eqs. 12-13)."""
        from wmr.dynamics import wheel_to_channel

        if self.tau_r is None:
            raise ConfigError(
                "tau_r: this log has motor voltages (u_r [V], u_l [V]); the reduced fit needs "
                "the applied wheel torques (tau_r [N m], tau_l [N m])"
            )
        return wheel_to_channel(self.tau_r, self.tau_l, self.wheel_radius, self.half_track)


# --- reading ----------------------------------------------------------------------------------


def _number(field: str, where: str, text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ConfigError(f"{field}: {where}: {text.strip()!r} is not a number") from None
    if not math.isfinite(x):
        raise ConfigError(f"{field}: {where}: {text.strip()} is not finite")
    return x


def _header_value(key: str, unit: str | None, value: str, line: int) -> object:
    want = HEADER_UNITS[key]
    if (unit or "") != want:
        got = f"[{unit}]" if unit is not None else "no unit"
        raise ConfigError(
            f"{key}: header line {line}: {got}, expected " + (f"[{want}]" if want else "no unit")
        )
    if key == "name":
        return value
    x = _number(key, f"header line {line}", value)
    if x <= 0.0:
        raise ConfigError(f"{key}: header line {line}: must be > 0, got {value}")
    return x


def read_csv(path: str | Path) -> RobotLog:
    """Read and validate the CSV log at ``path`` (module docstring); ConfigError otherwise."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else type(exc).__name__
        raise ConfigError(f"log: cannot read {str(path)!r}: {why}") from None
    lines = text.splitlines()
    if not lines or lines[0].strip() != MAGIC:
        raise ConfigError(f"log: {str(path)!r} does not start with the line {MAGIC!r}")
    header: dict[str, object] = {}
    i = 1
    while i < len(lines) and (lines[i].startswith("#") or not lines[i].strip()):
        m = _HEADER.match(lines[i])
        if m and m.group(1) in HEADER_UNITS:
            header[m.group(1)] = _header_value(m.group(1), m.group(2), m.group(3), i + 1)
        i += 1
    if i == len(lines):
        raise ConfigError("time: no column row (expected 'time [s],...' after the header)")
    head_line = i + 1
    rows = list(csv.reader(lines[i:]))
    columns = _columns(rows[0], head_line)
    data = {name: [] for name in columns}
    for n, row in enumerate(rows[1:], start=head_line + 1):
        if not row or not "".join(row).strip():
            continue
        if len(row) != len(columns):
            raise ConfigError(
                f"{columns[min(len(row), len(columns) - 1)]}: line {n}: {len(row)} cells, "
                f"the column row has {len(columns)}"
            )
        for name, cell in zip(columns, row, strict=True):
            data[name].append(_number(name, f"line {n}", cell))
    arrays = {k: np.array(v, dtype=float) for k, v in data.items()}
    return _build(arrays, header, path.stem, head_line)


def _columns(cells: list[str], line: int) -> list[str]:
    names = []
    for cell in cells:
        m = _COLUMN.match(cell)
        if not m:
            raise ConfigError(f"log: line {line}: column {cell.strip()!r} is not 'name [unit]'")
        name, unit = m.group(1), m.group(2)
        if name not in UNITS:
            raise ConfigError(f"{name}: unknown column; columns: {', '.join(UNITS)}")
        if unit is None:
            raise ConfigError(f"{name}: no unit; write the column as '{name} [{UNITS[name]}]'")
        if unit.strip() != UNITS[name]:
            raise ConfigError(f"{name}: unit [{unit.strip()}], expected [{UNITS[name]}]")
        if name in names:
            raise ConfigError(f"{name}: column given twice")
        names.append(name)
    if "time" not in names:
        raise ConfigError("time: missing column 'time [s]'")
    for what, alternatives in GROUPS:
        have = [alt for alt in alternatives if any(c in names for c in alt)]
        if len(have) > 1:
            raise ConfigError(
                f"{have[1][0]}: {what} given twice (as {', '.join(have[0])} and as "
                f"{', '.join(have[1])}); a log has one of them"
            )
        if not have:
            first = alternatives[0]
            raise ConfigError(
                f"{first[0]}: missing column '{first[0]} [{UNITS[first[0]]}]' ({what}: "
                + " or ".join(", ".join(f"{c} [{UNITS[c]}]" for c in alt) for alt in alternatives)
                + ")"
            )
        for c in have[0]:
            if c not in names:
                raise ConfigError(f"{c}: missing column '{c} [{UNITS[c]}]' ({what})")
    if "gyro_z" not in names:
        raise ConfigError("gyro_z: missing column 'gyro_z [rad/s]'")
    pose = [c for c in POSE if c in names]
    if pose and len(pose) != 3:
        miss = next(c for c in POSE if c not in names)
        raise ConfigError(
            f"{miss}: missing column '{miss} [{UNITS[miss]}]' (the pose is x, y, theta)"
        )
    return names


def check_time(t: np.ndarray, line0: int = 1) -> None:
    """ConfigError unless ``t`` [s] is strictly increasing without gaps (a step over
    :data:`GAP_FACTOR` times the median step); ``line0``: the file line of ``t[0]``."""
    if len(t) < MIN_ROWS:
        raise ConfigError(f"time: {len(t)} samples; a log needs at least {MIN_ROWS}")
    step = np.diff(t)
    bad = np.flatnonzero(step <= 0.0)
    if bad.size:
        k = int(bad[0]) + 1
        raise ConfigError(
            f"time: not increasing at line {line0 + k} ({t[k]:.9g} s after {t[k - 1]:.9g} s)"
        )
    period = float(np.median(step))
    gap = np.flatnonzero(step > GAP_FACTOR * period)
    if gap.size:
        k = int(gap[0]) + 1
        raise ConfigError(
            f"time: gap of {step[k - 1]:.6g} s at line {line0 + k} (sample period {period:.6g} s)"
        )


def _build(arrays: dict, header: dict, stem: str, head_line: int) -> RobotLog:
    for key, unit in (("wheel_radius", "m"), ("half_track", "m")):
        if key not in header:
            raise ConfigError(f"{key}: missing header line '# {key} [{unit}] = ...'")
    t = arrays["time"]
    check_time(t, head_line + 1)
    if "encoder_r" in arrays:
        if "counts_per_rev" not in header:
            raise ConfigError(
                "counts_per_rev: missing header line '# counts_per_rev = ...' (the log has "
                "encoder counts)"
            )
        scale = 2.0 * math.pi / header["counts_per_rev"]
        # central differences: the speed at each sample from its neighbours' counts
        w_r = np.gradient(arrays["encoder_r"] * scale, t)
        w_l = np.gradient(arrays["encoder_l"] * scale, t)
    else:
        w_r, w_l = arrays["wheel_speed_r"], arrays["wheel_speed_l"]
    pose = tuple(arrays[c] for c in POSE) if "x" in arrays else None
    return RobotLog(
        t=t,
        tau_r=arrays.get("tau_r"),
        tau_l=arrays.get("tau_l"),
        u_r=arrays.get("u_r"),
        u_l=arrays.get("u_l"),
        wheel_speed_r=w_r,
        wheel_speed_l=w_l,
        gyro_z=arrays["gyro_z"],
        pose=pose,
        wheel_radius=header["wheel_radius"],
        half_track=header["half_track"],
        name=str(header.get("name", stem)),
    )


# --- from a trace, and writing ----------------------------------------------------------------


def from_trace(trace, pose: bool = True) -> RobotLog:
    """The log a robot would have written of the run ``trace``: the applied wheel torques, the
    wheel speeds and yaw rate the controller measured (``v_meas``, ``omega_meas`` where the run
    had measurement noise) as ideal encoders rolling without slip would report them,
    ``w_{r,l} = (v +- R omega) / r``, and (``pose``) the true pose. Needs every control step
    recorded (``record_every = 1``: the commands change every step)."""
    every = trace.meta.get("record_every", 1)
    if every != 1:
        raise ConfigError(
            f"record_every: a log needs every control step recorded (record_every = 1), got {every}"
        )
    r, R = float(trace.meta["r"]), float(trace.meta["R"])
    v = trace["v_meas"] if "v_meas" in trace else trace["v"]
    w = trace["omega_meas"] if "omega_meas" in trace else trace["omega"]
    return RobotLog(
        t=np.array(trace["t"], dtype=float),
        tau_r=np.asarray(trace["tau_r_applied"], dtype=float),
        tau_l=np.asarray(trace["tau_l_applied"], dtype=float),
        u_r=None,
        u_l=None,
        wheel_speed_r=(v + R * w) / r,
        wheel_speed_l=(v - R * w) / r,
        gyro_z=np.array(w, dtype=float),
        pose=tuple(np.array(trace[c], dtype=float) for c in POSE) if pose else None,
        wheel_radius=r,
        half_track=R,
        name=str(trace.meta.get("scenario", "run")),
    )


def write_csv(log: RobotLog, path: str | Path) -> Path:
    """Write ``log`` in the CSV format (17 significant digits: every float reads back
    exactly)."""
    cols = [("time", log.t)]
    if log.has_torques:
        cols += [("tau_r", log.tau_r), ("tau_l", log.tau_l)]
    else:
        cols += [("u_r", log.u_r), ("u_l", log.u_l)]
    cols += [
        ("wheel_speed_r", log.wheel_speed_r),
        ("wheel_speed_l", log.wheel_speed_l),
        ("gyro_z", log.gyro_z),
    ]
    if log.pose is not None:
        cols += list(zip(POSE, log.pose, strict=True))
    head = "\n".join(
        [
            MAGIC,
            f"# name = {log.name}",
            f"# wheel_radius [m] = {log.wheel_radius!r}",
            f"# half_track [m] = {log.half_track!r}",
            ",".join(f"{n} [{UNITS[n]}]" for n, _ in cols),
        ]
    )
    path = Path(path)
    np.savetxt(
        path,
        np.column_stack([c for _, c in cols]),
        fmt="%.17g",
        delimiter=",",
        header=head,
        comments="",
    )
    return path


def load_input(spec: str | Path) -> RobotLog:
    """``spec``: a ``wmr run`` output directory (its trace.npz, exported with
    :func:`from_trace`) or a CSV log file."""
    from wmr.trace import Trace

    p = Path(spec)
    if p.is_dir():
        trace_path = p / "trace.npz"
        if not trace_path.is_file():
            raise ConfigError(f"input: {str(p)!r} is a directory without trace.npz (not a run)")
        try:
            trace = Trace.load(trace_path)
        except Exception as exc:
            raise ConfigError(f"input: cannot read {str(trace_path)!r}: {exc}") from None
        if trace.meta.get("status") == "diverged":
            raise ConfigError(f"input: {str(p)!r} holds a diverged run")
        return from_trace(trace)
    if p.is_file():
        return read_csv(p)
    raise ConfigError(f"input: {str(p)!r} is neither a run directory nor a CSV log file")
