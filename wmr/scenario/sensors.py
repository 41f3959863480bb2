"""The robot's sensors (scenario ``[sensors]``): turning the plant's true state into what the
controller sees, per control step, seeded, the same model on both plants.

With every field at its default the loop never builds a :class:`Sensors` and measures as
before this table existed (the plant's v, omega, pose and wheel speeds: ground truth). Set,
per control step k (t_k = k dt):

* **wheel encoders** count from the wheel angle ``phi`` [rad] (MuJoCo: the wheel joint's
  angle, ``qpos``; the ideal plant, which rolls without slipping: ``phi_r = (s + R psi) / r``,
  ``phi_l = (s - R psi) / r`` from the arc length s and heading psi it has travelled,
  recovered exactly from each step's arc, :class:`RollingWheels`). With ``counts_per_rev``
  = N the count is ``c = floor(phi N / 2 pi)`` and the wheel speed the count difference over
  the control period, ``2 pi (c_k - c_{k-1}) / (N dt)`` [rad/s]: it takes only those
  quantized values. Without it (ideal encoders) the speed is ``(phi_k - phi_{k-1}) / dt``,
  the step's mean speed. Before step 0 the wheel is taken to have turned at its initial
  speed (``phi_{-1} = phi_0 - w_0 dt``). The encoder velocity estimate is ``v = r (w_r +
  w_l) / 2``, ``omega = r (w_r - w_l) / (2 R)`` on the controller's nominal r, R.
* **a gyro** reads ``omega + b_k + n_k``: bias ``b_0 = gyro_bias`` [rad/s] that walks, ``b_{k+1}
  = b_k + gyro_bias_walk sqrt(dt) N(0, 1)`` (a random-walk density [rad/s/sqrt(s)]), and white
  noise of density ``gyro_noise`` [rad/s/sqrt(Hz)] seen through the control period's sample,
  ``n_k = gyro_noise / sqrt(dt) N(0, 1)`` (the standard discretizations: a sample of band-
  limited white noise of two-sided density S^2 averaged over dt has variance S^2 / dt; a
  Wiener process of density q grows by variance q^2 dt per step).
* **the pose the controller sees**: ``truth`` (motion capture: the plant's), ``odometry``
  (dead reckoning from the encoders: each step's arc ``ds = r (dphi_r + dphi_l) / 2``,
  ``dpsi = r (dphi_r - dphi_l) / (2 R)``, integrated exactly as an arc,
  :func:`wmr.dynamics.arc_step`, from the known initial pose) or ``odometry+gyro`` (the arc
  length from the encoders, the turn from the gyro, trapezoidal: ``dpsi = dt (g_{k-1} +
  g_k) / 2``).
* **a measurement delay** of ``delay`` [s], a whole number k of control steps: the controller
  sees at step n everything sensed at step ``n - k`` (before step k: what was sensed at step 0).

Which v and omega the controller gets: ``velocity`` (``truth``, ``encoders``) and ``omega``
(``truth``, ``encoders``, ``gyro``); ``[noise]`` still adds its white noise on top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from wmr import _validate as V
from wmr.actuators import delay_steps
from wmr.dynamics import arc_step, sinc
from wmr.errors import ConfigError

VELOCITIES = ("truth", "encoders")
OMEGAS = ("truth", "encoders", "gyro")
POSES = ("truth", "odometry", "odometry+gyro")
TWO_PI = 2.0 * math.pi
#: The pose the controller saw, recorded when it is not the plant's (``pose`` odometry).
POSE_SIGNALS = ("x_meas", "y_meas", "theta_meas")
_CHUNK = 250  # steps of gyro noise drawn at once (the draw at step k does not depend on it)


@dataclass(frozen=True)
class SensorSpec:
    """The sensors of ``[sensors]`` (module docstring); the defaults are ground truth.

    Attributes:
        velocity: The controller's v: ``"truth"`` (the plant's) or ``"encoders"``.
        omega: The controller's omega: ``"truth"``, ``"encoders"`` or ``"gyro"``.
        pose: The controller's x, y, theta: ``"truth"``, ``"odometry"`` or
            ``"odometry+gyro"``.
        counts_per_rev: Encoder counts per wheel revolution [-] (an integer >= 1); None:
            ideal (unquantized) encoders.
        gyro_bias: The gyro's initial bias [rad/s].
        gyro_bias_walk: Its bias random-walk density [rad/s/sqrt(s)] (>= 0).
        gyro_noise: Its white-noise density [rad/s/sqrt(Hz)] (>= 0).
        delay: Measurement delay [s] (>= 0), a whole number of control steps.
        seed: The gyro noise generator's seed (integer >= 0).
    """

    velocity: str = "truth"
    omega: str = "truth"
    pose: str = "truth"
    counts_per_rev: int | None = None
    gyro_bias: float = 0.0
    gyro_bias_walk: float = 0.0
    gyro_noise: float = 0.0
    delay: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        V.choice("sensors.velocity", self.velocity, VELOCITIES)
        V.choice("sensors.omega", self.omega, OMEGAS)
        V.choice("sensors.pose", self.pose, POSES)
        c = self.counts_per_rev
        if c is not None and (isinstance(c, bool) or not isinstance(c, int) or c < 1):
            raise ConfigError(
                f"sensors.counts_per_rev: expected an integer >= 1 (leave it out for ideal "
                f"encoders), got {V.show(c)}"
            )
        object.__setattr__(self, "gyro_bias", V.finite("sensors.gyro_bias", self.gyro_bias))
        for name in ("gyro_bias_walk", "gyro_noise", "delay"):
            object.__setattr__(self, name, V.nonnegative(f"sensors.{name}", getattr(self, name)))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"sensors.seed: expected an integer >= 0, got {V.show(self.seed)}")

    @property
    def active(self) -> bool:
        """True if the controller sees anything but the plant's state (a seed alone is not)."""
        return any(getattr(self, f.name) != f.default for f in fields(self) if f.name != "seed")

    @property
    def gyro(self) -> bool:
        """True if the gyro is read (omega or the pose's turn come from it)."""
        return self.omega == "gyro" or self.pose == "odometry+gyro"

    def delay_steps(self, dt: float) -> int:
        """:attr:`delay` in control steps of ``dt`` [s]."""
        return delay_steps("sensors.delay", self.delay, dt)


class RollingWheels:
    """The wheel angles [rad] of a plant that rolls without slipping (the ideal plant), from
    its pose: each step's arc (length ``ds``, turn ``dpsi``) is recovered from the pose change
    (``dpsi`` = the heading change, ``ds`` = the chord over ``sinc(dpsi / 2)``, the inverse of
    :func:`wmr.dynamics.arc_step`), so the angles are exact to round-off."""

    def __init__(self, plant):
        self.plant = plant
        self._inv_r = 1.0 / plant.robot.r
        self._R = plant.robot.R

    def reset(self) -> None:
        p = self.plant
        self._x, self._y, self._th = p.x, p.y, p.theta
        self.phi_r = self.phi_l = 0.0

    def __call__(self) -> tuple[float, float]:
        p = self.plant
        x, y, th = p.x, p.y, p.theta
        dx, dy, dpsi = x - self._x, y - self._y, th - self._th
        half = 0.5 * dpsi
        chord = math.hypot(dx, dy)
        if dx * math.cos(self._th + half) + dy * math.sin(self._th + half) < 0.0:
            chord = -chord  # backwards
        ds = chord / sinc(half)
        self._x, self._y, self._th = x, y, th
        self.phi_r += (ds + self._R * dpsi) * self._inv_r
        self.phi_l += (ds - self._R * dpsi) * self._inv_r
        return self.phi_r, self.phi_l


class JointWheels:
    """The wheel angles [rad] of a plant that has wheel joints (MuJoCo: ``wheel_angles()``,
    the joints' ``qpos``, slip included), from where they were at reset."""

    def __init__(self, plant):
        self.read = plant.wheel_angles

    def reset(self) -> None:
        self._r0, self._l0 = self.read()

    def __call__(self) -> tuple[float, float]:
        right, left = self.read()
        return right - self._r0, left - self._l0


class Sensors:
    """The per-step sensor model of ``spec`` on ``plant``, for a controller whose model of
    the robot is ``robot`` (its r, R turn wheel speeds into v, omega), control period ``dt``.

    :meth:`reset` at the plant's initial state, then :meth:`measure` once per control step
    (after the plant advanced) returns ``(v, omega, x, y, theta, w_r, w_l)`` as the controller
    sees it (delayed). Sensed signals are also kept as attributes of the last step (undelayed):
    ``v_enc, omega_enc, gyro, bias``."""

    def __init__(self, spec: SensorSpec, plant, robot, dt: float):
        self.spec = spec
        self.plant = plant
        self.dt = dt
        self._wheels = (
            JointWheels(plant) if hasattr(plant, "wheel_angles") else RollingWheels(plant)
        )
        self._cpr = spec.counts_per_rev
        # [rad] per count, and the wheel speed of one count per control period [rad/s]
        self._q = 1.0 if self._cpr is None else TWO_PI / self._cpr
        self._unit = 1.0 / dt if self._cpr is None else TWO_PI / (self._cpr * dt)
        self._half_r = 0.5 * robot.r
        self._r_over_2R = robot.r / (2.0 * robot.R)
        self._k = spec.delay_steps(dt)
        self._gyro = spec.gyro
        self._white = spec.gyro_noise / math.sqrt(dt)  # [rad/s] per sample
        self._walk = spec.gyro_bias_walk * math.sqrt(dt)  # [rad/s] per step
        self._odometry = spec.pose != "truth"
        self._pose_gyro = spec.pose == "odometry+gyro"

    def _count(self, phi: float) -> float:
        """What the encoder reports of angle ``phi`` [rad]: its count ``floor(phi N / 2 pi)``
        (a float holding an integer), or ``phi`` itself for ideal encoders."""
        return phi if self._cpr is None else float(math.floor(phi * self._cpr / TWO_PI))

    def reset(self) -> None:
        p = self.plant
        self._wheels.reset()
        self._rng = np.random.default_rng(self.spec.seed)
        self._noise = []
        self._i = 0
        self.bias = self.spec.gyro_bias
        dt = self.dt
        # one step before 0, at the initial wheel speeds (module docstring)
        self._c_r = self._count(-p.wheel_speed_r * dt)
        self._c_l = self._count(-p.wheel_speed_l * dt)
        self._x, self._y, self._th = p.x, p.y, p.theta
        self._started = False
        self._g_prev = 0.0
        self._ring = [None] * (self._k + 1)
        self._n = 0

    def _draw(self) -> tuple[float, float]:
        if self._i == len(self._noise):
            # per step (white, walk), drawn a chunk at a time as plain floats
            self._noise = self._rng.standard_normal((_CHUNK, 2)).tolist()
            self._i = 0
        n = self._noise[self._i]
        self._i += 1
        return n[0], n[1]

    def measure(self) -> tuple:
        p = self.plant
        phi_r, phi_l = self._wheels()
        c_r, c_l = self._count(phi_r), self._count(phi_l)
        dc_r, dc_l = c_r - self._c_r, c_l - self._c_l  # exact: integers in floats
        self._c_r, self._c_l = c_r, c_l
        w_r, w_l = dc_r * self._unit, dc_l * self._unit
        self.v_enc = v_enc = self._half_r * (w_r + w_l)
        self.omega_enc = w_enc = self._r_over_2R * (w_r - w_l)
        g = None
        if self._gyro:
            white, walk = self._draw()
            g = p.omega + self.bias + self._white * white
            self.bias += self._walk * walk
            self.gyro = g
        s = self.spec
        v = v_enc if s.velocity == "encoders" else p.v
        w = w_enc if s.omega == "encoders" else (g if s.omega == "gyro" else p.omega)
        if self._odometry:
            if not self._started:  # step 0: the known initial pose
                self._started = True
                x, y, th = self._x, self._y, self._th
            else:
                da_r, da_l = dc_r * self._q, dc_l * self._q  # the wheels' turn [rad]
                ds = self._half_r * (da_r + da_l)
                if self._pose_gyro:
                    dpsi = 0.5 * self.dt * (self._g_prev + g)
                else:
                    dpsi = self._r_over_2R * (da_r - da_l)
                x, y, th = arc_step(self._x, self._y, self._th, ds, dpsi)
            self._x, self._y, self._th = x, y, th
            if g is not None:
                self._g_prev = g
        else:
            x, y, th = p.x, p.y, p.theta
        out = (v, w, x, y, th, w_r, w_l)
        if self._k == 0:
            return out
        ring = self._ring
        n = self._n
        ring[n % len(ring)] = out
        self._n = n + 1
        # what was sensed k steps ago (before step k: at step 0)
        return ring[(n - self._k) % len(ring)] if n >= self._k else ring[0]
