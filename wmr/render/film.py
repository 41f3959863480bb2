"""The film: frames captured in the MuJoCo plant's ``frame_callback`` and the scene's
decorations drawn into each (trail, reference, disturbance wrench, HUD).

What the picture shows:

* the robot (the scene's MJCF geometry) and the reference: the arena's red path markers
  (one lap, trajectory mode), a green arrow at the reference robot's pose (eq. 31), and in
  velocity mode the dashed path the reference velocities would trace from the initial pose;
* the robot's trail: its recorded positions of the last :data:`TRAIL_SECONDS` s (cyan, at most
  :data:`TRAIL_SEGMENTS` segments);
* the disturbance wrench on the chassis: an orange arrow along the applied force
  ``-d_v * heading`` whose length is ``FORCE_ARROW_M * |d_v| / max|d_v|`` (the maximum over
  the run's control steps; the HUD prints the scale), and a magenta arc about the vertical for the
  applied torque ``-d_w`` sweeping ``TORQUE_ARC_RAD * |d_w| / max|d_w|`` in its sense;
* a HUD (:mod:`wmr.render.hud`) with time, ``e'_v``, ``e'_w``, ``|pos err|`` and ``theta_e``
  (trajectory), ``d_v``, ``d_w``, taken from the recorded trace at the frame's step, and a live
  error plot.

Cameras: ``track`` (the scene's ``trackcom`` camera: follows the robot's centre of mass without
rotating with it, so it is smooth) and ``top`` (fixed, framing the reference path).
Quality: ``fast`` (no shadows, reflections, skybox or antialiasing; coarse tessellation) and
``pretty`` (shadows with a 1024 shadow map, floor reflections, skybox; no multisampling: on
a CPU rasterizer it costs 2.4x to 3.5x the frame time).
"""

from __future__ import annotations

import copy
import math
import sys

import numpy as np

from wmr.errors import ConfigError
from wmr.render.backend import _renderer
from wmr.render.options import QUALITY, RenderOptions, frame_schedule

TRAIL_SECONDS = 5.0  # [s] of trail behind the robot
TRAIL_SEGMENTS = 40  # at most, whatever the run's record rate (each geom costs)
PATH_GEOMS = 48  # the arena's path markers drawn at most (see _Film._path_to_boxes)
FORCE_ARROW_M = 0.4  # [m] arrow length of the largest |d_v| of the video
TORQUE_ARC_RAD = 1.5 * math.pi  # [rad] arc sweep of the largest |d_w| of the video
TORQUE_ARC_RADIUS = 0.3  # [m]
NOMINAL_PATH_SEGMENTS = 60

_RGBA_TRAIL = (0.1, 0.85, 1.0, 1.0)
_RGBA_REFERENCE = (0.2, 0.9, 0.3, 1.0)
_RGBA_NOMINAL = (0.95, 0.2, 0.2, 0.8)  # the arena's path marker colour
_RGBA_FORCE = (1.0, 0.55, 0.0, 1.0)
_RGBA_TORQUE = (0.9, 0.25, 0.9, 1.0)


_PLANT_CLASS = None


def _filmed_plant_class():
    """A MujocoPlant that tells its film about the trace arrays (the HUD reads the recorded
    values); frames come through ``frame_callback``, which MujocoPlant calls after reset
    (frame 0 at t = 0) and after every step. Nothing about the simulation changes."""
    global _PLANT_CLASS
    if _PLANT_CLASS is None:
        from wmr.plants.mujoco import MujocoPlant

        class FilmedPlant(MujocoPlant):
            film = None

            def bind(self, arrays) -> None:
                super().bind(arrays)
                if self.film is not None:
                    self.film.arrays = arrays

        _PLANT_CLASS = FilmedPlant
    return _PLANT_CLASS


def _nominal_path(sc, duration: float):
    """Velocity mode: xy points [m] the reference velocities trace from the initial pose
    (exact arc integration of the unicycle over 10 ms steps), at most one lap."""
    from wmr.loop import initial_pose

    x, y, th = initial_pose(sc)
    h = 0.01
    n = int(math.ceil(duration / h))
    pts = [(x, y)]
    turned = 0.0
    for k in range(n):
        v0, w0, _, _ = sc.reference.at((k + 0.5) * h)
        dth = w0 * h
        if abs(dth) < 1e-9:
            x += v0 * h * math.cos(th)
            y += v0 * h * math.sin(th)
        else:
            x += v0 / w0 * (math.sin(th + dth) - math.sin(th))
            y -= v0 / w0 * (math.cos(th + dth) - math.cos(th))
        th += dth
        turned += abs(dth)
        pts.append((x, y))
        if turned >= 2 * math.pi:
            break
    stride = max(1, math.ceil((len(pts) - 1) / NOMINAL_PATH_SEGMENTS))
    out = pts[::stride]
    if out[-1] != pts[-1]:
        out.append(pts[-1])
    return out


class _Film:
    """Captures the frames of one run. Hooked to the plant: ``on_step`` after reset and after
    every control step; ``finish`` after the loop."""

    def __init__(self, mujoco, sc, plant, opts: RenderOptions, sink, progress, steps=None):
        self.mj = mujoco
        self.sc = sc
        self.opts = opts
        self.sink = sink
        self.plant = plant
        # steps: frame_schedule(sc, opts.fps)[0], if the caller has it
        self.steps = frame_schedule(sc, opts.fps)[0] if steps is None else steps
        self._steps = self.steps.tolist()
        self.count = len(self._steps)
        self.next = 0  # next frame index to capture
        self.pending = None  # (i, k, buffer) captured, HUD not yet drawn
        self.emitted = 0
        self.arrays = None
        self.every = sc.record_every
        self.dt = sc.control_dt
        self.inv_dt = 1.0 / sc.control_dt
        self.trajectory = sc.mode == "trajectory"

        # Render-only copy of the compiled model: quality and marker geometry change here.
        m = copy.deepcopy(plant.model)
        q = QUALITY[opts.quality]
        m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), opts.width)
        m.vis.global_.offheight = max(int(m.vis.global_.offheight), opts.height)
        m.vis.quality.shadowsize = q["shadowsize"]
        m.vis.quality.offsamples = q["offsamples"]
        m.vis.quality.numslices = q["numslices"]
        m.vis.quality.numstacks = q["numstacks"]
        for g in range(m.ngeom):  # rendering grid of planes only; collision ignores it
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
                m.geom_size[g][2] = max(float(m.geom_size[g][2]), q["floor_grid"])
        self._path_to_boxes(m)
        self.model = m
        self.renderer = _renderer(mujoco, m, opts.width, opts.height)
        F = mujoco.mjtRndFlag
        flags = self.renderer.scene.flags
        flags[F.mjRND_SHADOW] = q["shadow"]
        flags[F.mjRND_REFLECTION] = q["reflection"]
        flags[F.mjRND_SKYBOX] = q["skybox"]
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        cam.fixedcamid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, opts.camera)
        if cam.fixedcamid < 0:
            raise ConfigError(f"camera: the scene has no camera {opts.camera!r}")
        self.camera = cam
        self.option = mujoco.MjvOption()

        # Overlay scales from the disturbance over the video's frames.
        from wmr.scenario.disturbances import split_channels

        sig_v, sig_w = split_channels(sc.disturbances)
        # Sampled at the control steps (at most 100k samples), not at the frames: frames can
        # alias a sinusoid (the paper's 20 Hz d_v is zero at every frame of a 10 fps video).
        n = sc.steps
        stride = max(1, n // 100_000)
        ts = [k * sc.control_dt for k in range(0, n + 1, stride)]
        self.dv_max = max((abs(sig_v.value(t)) for t in ts), default=0.0)
        self.dw_max = max((abs(sig_w.value(t)) for t in ts), default=0.0)
        self.dv_max = self.dv_max if self.dv_max > 1e-12 else 0.0
        self.dw_max = self.dw_max if self.dw_max > 1e-12 else 0.0
        self.nominal = None if self.trajectory else _nominal_path(sc, sc.duration)
        self._eye = np.eye(3).ravel()
        self._zero3 = np.zeros(3)
        self._a = np.zeros(3)
        self._b = np.zeros(3)
        self._rgba = {
            k: np.array(v, np.float32)
            for k, v in (
                ("trail", _RGBA_TRAIL),
                ("ref", _RGBA_REFERENCE),
                ("nominal", _RGBA_NOMINAL),
                ("force", _RGBA_FORCE),
                ("torque", _RGBA_TORQUE),
            )
        }

        self.hud = None
        if opts.hud:
            from wmr.render.hud import Hud

            parts = []
            if self.dv_max > 0:
                parts.append(f"arrow {FORCE_ARROW_M:g} m = {self.dv_max:.3g} N")
            if self.dw_max > 0:
                parts.append(f"arc {math.degrees(TORQUE_ARC_RAD):.0f} deg = {self.dw_max:.3g} N m")
            self.hud = Hud(
                opts.width,
                opts.height,
                f"{sc.name}  [mujoco, {opts.camera}, {opts.quality}]",
                self.trajectory,
                self.count / opts.fps,
                legend=("scale: " + ", ".join(parts)) if parts else "",
            )
        self.bar = None
        if progress is None:
            progress = sys.stderr.isatty()
        if progress:
            from tqdm import tqdm

            self.bar = tqdm(total=self.count, desc=f"render {sc.name}", unit="frame", leave=False)

    def _path_to_boxes(self, m) -> None:
        """Draw the arena's path capsules as thin boxes, and at most ~PATH_GEOMS of them.

        On a CPU rasterizer every drawn geom costs tens of microseconds and a capsule hundreds
        of triangles: the path's 126 capsules took more time than the rest of the frame. Of each
        run of ``f`` consecutive segments the middle one is kept, as a box ``f`` times as long
        (its pose comes from the physics data, so only type, size and group can change here);
        the others move to the hidden group 5. On the paper circle (126 segments of 0.1 m,
        f = 3) the long boxes' ends stray ~6 mm from the arc: invisible at 2 cm width.
        """
        mj = self.mj
        ids = [
            g
            for g in range(m.ngeom)
            if (mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, g) or "").startswith("path_")
            and m.geom_type[g] == mj.mjtGeom.mjGEOM_CAPSULE
        ]
        f = max(1, math.ceil(len(ids) / PATH_GEOMS))
        f += 1 - f % 2  # odd: the kept box is centred on its run
        for n, g in enumerate(ids):
            if n % f != f // 2 and not (n == len(ids) - 1 and n % f < f // 2):
                m.geom_group[g] = 5
                continue
            r, half = float(m.geom_size[g, 0]), float(m.geom_size[g, 1])
            m.geom_type[g] = mj.mjtGeom.mjGEOM_BOX
            m.geom_size[g] = (r, r, f * half + r)
            m.geom_rbound[g] = math.sqrt(2 * r * r + (f * half + r) ** 2)

    # -- hooks -----------------------------------------------------------------------------------

    def on_step(self, plant) -> None:
        k = int(round(plant.t * self.inv_dt))
        if self.pending is not None and k > self.pending[1]:
            self._finalize()
        if self.next < self.count and k == self._steps[self.next]:
            self._capture(plant, k)

    def _capture(self, plant, k: int) -> None:
        i = self.next
        buf = self.sink.buffer(i)
        r = self.renderer
        r.update_scene(plant.data, self.camera, self.option)
        self._decorate(plant, k)
        r.render(out=buf)
        self.pending = (i, k, buf)
        self.next += 1

    def _finalize(self, arrays=None) -> None:
        i, k, buf = self.pending
        self.pending = None
        arrays = self.arrays if arrays is None else arrays
        if self.hud is not None and arrays is not None:
            j = k // self.every
            a = arrays
            # plot history: at most ~2 points per panel pixel
            stride = max(1, (j + 1) // 400)
            t_hist = a["t"][: j + 1 : stride]
            de_v, de_w = self._velocity_errors(a, slice(j, j + 1))
            values = {
                "t": k * self.dt,
                "d_v": a["d_v"][j],
                "d_w": a["d_w"][j],
                "v": a["v"][j],
                "omega": a["omega"][j],
            }
            if de_v is not None:
                values["de_v"], values["de_w"] = de_v[0], de_w[0]
            if self.trajectory:
                xe, ye = a["x_e"][j], a["y_e"][j]
                values["pos_err"] = math.hypot(xe, ye)
                values["theta_e"] = a["theta_e"][j]
                curves = (np.hypot(a["x_e"][: j + 1 : stride], a["y_e"][: j + 1 : stride]),)
                names = (("|pos err|", "m"),)
            else:
                curves = self._velocity_errors(a, slice(0, j + 1, stride))
                names = (("e'_v", "m/s"), ("e'_w", "rad/s"))
            self.hud.draw(buf, values, t_hist, curves, names)
        self.sink.emit(i, buf)
        self.emitted += 1
        if self.bar is not None:
            self.bar.update(1)

    def _velocity_errors(self, a, sl: slice):
        """``(e'_v, e'_w)`` over the samples ``sl``: what the controller recorded (the paper's
        ``de_v``, ``de_w``), else in velocity mode ``v - v_d(t)`` from the reference (any
        controller); None in trajectory mode for a controller that has no velocity command."""
        if "de_v" in a and "de_w" in a:
            return a["de_v"][sl], a["de_w"][sl]
        if self.trajectory:
            return None, None
        ref, t = self.sc.reference, a["t"][sl]
        return (
            a["v"][sl] - (ref.v + ref.v_rate * t),
            a["omega"][sl] - (ref.omega + ref.omega_rate * t),
        )

    def finish(self, trace) -> None:
        if self.pending is not None:
            self._finalize(trace.signals)
        if self.emitted != self.count:
            raise RuntimeError(f"render: captured {self.emitted} of {self.count} frames")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        self.renderer.close()

    # -- user geoms ------------------------------------------------------------------------------

    def _decorate(self, plant, k: int) -> None:
        mj = self.mj
        scn = self.renderer.scene
        G = mj.mjtGeom
        a, b = self._a, self._b
        rgba = self._rgba
        room = scn.maxgeom - scn.ngeom

        def segment(kind, width, p0, p1, colour) -> bool:
            nonlocal room
            if room <= 0:
                return False
            g = scn.geoms[scn.ngeom]
            mj.mjv_initGeom(g, kind, self._zero3, self._zero3, self._eye, colour)
            a[:] = p0
            b[:] = p1
            mj.mjv_connector(g, kind, width, a, b)
            scn.ngeom += 1
            room -= 1
            return True

        # Trail: recorded positions of the last TRAIL_SECONDS, then the robot's current one.
        arrays = self.arrays
        if arrays is not None and k > 0:
            j_last = (k - 1) // self.every
            span = int(TRAIL_SECONDS / (self.dt * self.every))
            j0 = max(0, j_last - span)
            stride = max(1, -(-(j_last - j0) // TRAIL_SEGMENTS))
            xs = arrays["x"][j0 : j_last + 1 : stride].tolist() + [plant.x]
            ys = arrays["y"][j0 : j_last + 1 : stride].tolist() + [plant.y]
            z = 0.016
            for n in range(len(xs) - 1):
                if xs[n] != xs[n + 1] or ys[n] != ys[n + 1]:
                    segment(
                        G.mjGEOM_CAPSULE,
                        0.012,
                        (xs[n], ys[n], z),
                        (xs[n + 1], ys[n + 1], z),
                        rgba["trail"],
                    )

        t = k * self.dt
        if self.trajectory:  # reference robot of eq. 31: a green arrow at its pose
            xr, yr, thr = self.sc.reference.pose(t)
            segment(
                G.mjGEOM_ARROW,
                0.03,
                (xr, yr, 0.03),
                (xr + 0.3 * math.cos(thr), yr + 0.3 * math.sin(thr), 0.03),
                rgba["ref"],
            )
        elif self.nominal:
            pts = self.nominal
            for n in range(0, len(pts) - 1, 2):  # dashed
                segment(
                    G.mjGEOM_CAPSULE, 0.01, (*pts[n], 0.004), (*pts[n + 1], 0.004), rgba["nominal"]
                )

        # Disturbance wrench applied on the chassis: force -d_v heading, torque -d_w z.
        zc = plant.z + 0.12
        c, s = math.cos(plant.theta), math.sin(plant.theta)
        if self.dv_max > 0 and plant.d_v != 0.0:
            f = -plant.d_v / self.dv_max * FORCE_ARROW_M
            if abs(f) > 1e-3:
                segment(
                    G.mjGEOM_ARROW,
                    0.025,
                    (plant.x, plant.y, zc),
                    (plant.x + f * c, plant.y + f * s, zc),
                    rgba["force"],
                )
        if self.dw_max > 0 and plant.d_w != 0.0:
            sweep = -plant.d_w / self.dw_max * TORQUE_ARC_RAD
            if abs(sweep) > 0.02:
                n_seg = max(2, int(abs(sweep) / 0.6) + 1)
                rad = TORQUE_ARC_RADIUS
                phi0 = plant.theta + math.pi  # the arc starts behind the robot
                prev = (plant.x + rad * math.cos(phi0), plant.y + rad * math.sin(phi0), zc)
                for n in range(1, n_seg + 1):
                    phi = phi0 + sweep * n / n_seg
                    cur = (plant.x + rad * math.cos(phi), plant.y + rad * math.sin(phi), zc)
                    segment(
                        G.mjGEOM_ARROW if n == n_seg else G.mjGEOM_CAPSULE,
                        0.02 if n == n_seg else 0.008,
                        prev,
                        cur,
                        rgba["torque"],
                    )
                    prev = cur
