"""Scenarios into the kernels' arrays (Python, once per batch or run): per run a column of
each array, with the numbers the scalar objects compute for themselves (the observers'
discretizations by :func:`wmr.control.observers.make_observer`, the bleed gain, the payload
schedule of :class:`wmr.plants.base.Plant`), so the kernels start from the same floats."""

from __future__ import annotations

import math

import numpy as np

from wmr.control.anti_windup import DEMAND_SIGNALS, bleed_gain
from wmr.control.laws import TWO_OVER_PI
from wmr.control.observers import make_observer
from wmr.control.paper_controller import SIGNALS
from wmr.kernel import controller as KC
from wmr.kernel import plant as KP
from wmr.kernel import step as KS
from wmr.scenario.disturbances import split_channels
from wmr.scenario.params import TRACKING_LAWS
from wmr.trace import LOOP_SIGNALS, NOISE_SIGNALS, TRAJECTORY_SIGNALS

#: The observer's attributes in its rows of the parameter array, per built-in kind.
OBSERVER_ROWS = {
    "none": (),
    "dob": ("a", "_one_minus_a", "_gm"),
    "tde": ("_m_over_dt",),
    "eso": ("_a11", "_a12", "_a21", "_a22", "_b11", "_b12", "_b21", "_b22"),
}
assert set(OBSERVER_ROWS) == set(KC.OBSERVER_CODES)
assert set(KC.LAW_CODES) == set(TRACKING_LAWS)


def compiled(sc) -> bool:
    """Whether ``sc``'s controller is the kernel's: the paper's, a built-in observer and (in
    trajectory mode) law, and on a torque source (the aware variants fit into its constant
    range; a DC motor's moves with the wheel speed)."""
    return (
        sc.controller.kind == "paper"
        and sc.observer.kind in OBSERVER_ROWS
        and (sc.mode == "velocity" or sc.tracking.law in KC.LAW_CODES)
        and sc.actuator.kind == "torque"
    )


def structure_codes(sc) -> tuple[int, int, int]:
    """``(observer, law, anti_windup)`` codes of :mod:`wmr.kernel.controller`."""
    law = KC.LAW_CODES[sc.tracking.law] if sc.mode == "trajectory" else 0
    return KC.OBSERVER_CODES[sc.observer.kind], law, KC.ANTI_WINDUP_CODES[sc.controller.anti_windup]


def signal_names(sc) -> tuple[str, ...]:
    """The recorded signals of the kernel's loop, in its rows (:mod:`wmr.kernel.loop`)."""
    return (
        LOOP_SIGNALS
        + (TRAJECTORY_SIGNALS if sc.mode == "trajectory" else ())
        + (NOISE_SIGNALS if sc.noise.active else ())
        + SIGNALS
        + (DEMAND_SIGNALS if sc.controller.aware else ())
    )


def controller_params(scenarios, robots) -> np.ndarray:
    """The parameter array of the runs' controllers for their nominal ``robots``."""
    c = np.zeros((KC.N_C, len(scenarios)))
    cache: dict = {}
    for i, (sc, robot) in enumerate(zip(scenarios, robots, strict=True)):
        dt = sc.control_dt
        kp_v, kp_w = sc.gains.kp
        kd_v, kd_w = sc.gains.kd
        lo, hi = sc.actuator.build().torque_range(0.0)
        rho = sc.tracking.rho
        if sc.tracking.law == "paper":
            law = (rho[0] * TWO_OVER_PI, rho[1], rho[2] * TWO_OVER_PI)
        else:
            law = tuple(rho)
        col = [
            0.5 * dt,
            1.0 / dt,
            dt,
            kp_v,
            kp_w,
            kd_v,
            kd_w,
            0.5 * robot.r,
            1.0 / robot.R,
            1.0 / robot.r,
            robot.R / robot.r,
            bleed_gain(kp_v, kd_v, dt),
            bleed_gain(kp_w, kd_w, dt),
            lo,
            hi,
            1.0 if sc.controller.allocation == "scale" else 0.0,
            *law,
        ]
        c[: len(col), i] = col
        for ch, row in ((0, KC.C_OBS_V), (1, KC.C_OBS_W)):
            m = robot.inertia[ch]
            key = (sc.observer, ch, m, dt)
            if key not in cache:
                cache[key] = make_observer(sc.observer, ch, m, dt, sc.plugin_path)
            names = OBSERVER_ROWS[sc.observer.kind]
            c[row : row + len(names), i] = [getattr(cache[key], a) for a in names]
    return c


def plant_params(scenarios, robots) -> np.ndarray:
    """The ideal plants' parameter array of the runs' true ``robots``."""
    q = np.zeros((KP.N_Q, len(scenarios)))
    for i, (sc, r) in enumerate(zip(scenarios, robots, strict=True)):
        lo, hi = sc.actuator.build().torque_range(0.0)
        q[:, i] = (1.0 / r.m_w, 1.0 / r.r, r.R / r.r, r.R, lo, hi)
    return q


def references(scenarios) -> tuple[np.ndarray, np.ndarray]:
    """``(ref, rtab)``: the reference array (rows :data:`wmr.kernel.step.N_REF`: velocity mode
    ``(v, omega, v_rate, omega_rate)``, trajectory mode the circle ``(x0, y0, theta0, v_r,
    omega_r)``, then the run's table row or -1) and the tables of the trajectories whose speeds
    vary: ``rtab[row, k]`` is ``reference.motion(k dt)`` for the steps ``k = 0 .. steps`` of
    the runs (one structure: one ``dt``, one number of steps), computed here by the
    reference's own method, so the kernel reads the floats the Python loop computes. Runs of
    one reference share a row; :func:`tables_fit` bounds the tables' size."""
    ref = np.zeros((KS.N_REF, len(scenarios)))
    ref[KS.REF_TABLE] = -1.0
    rows: dict = {}
    for i, sc in enumerate(scenarios):
        r = sc.reference
        if sc.mode == "velocity":
            ref[:4, i] = (r.v, r.omega, r.v_rate, r.omega_rate)
        elif r.varying:
            ref[KS.REF_TABLE, i] = rows.setdefault(r, len(rows))
        else:
            ref[:5, i] = (*r.pose0, r.v, r.omega)
    if not rows:
        return ref, np.zeros((1, 1, KS.N_REF_TABLE))
    dt, steps = scenarios[0].control_dt, scenarios[0].steps
    rtab = np.empty((len(rows), steps + 1, KS.N_REF_TABLE))
    for r, row in rows.items():
        motion = r.motion
        rtab[row] = [motion(k * dt) for k in range(steps + 1)]  # t as the Python loop's
    return ref, rtab


#: The reference tables' size at most [bytes] (:func:`tables_fit`): beyond it the runs take
#: the Python loop, which evaluates each reference per step.
TABLE_BYTES = 1 << 28


def tables_fit(scenarios) -> bool:
    """Whether the reference tables of ``scenarios`` (one structure) stay within
    :data:`TABLE_BYTES`: a row of ``steps + 1`` steps per trajectory whose speeds vary."""
    sc0 = scenarios[0]
    if sc0.mode == "velocity":
        return True
    n_rows = len({sc.reference for sc in scenarios if sc.reference.varying})
    return n_rows * (sc0.steps + 1) * KS.N_REF_TABLE * 8 <= TABLE_BYTES


def events(scenarios, robots, dt: float):
    """``(ev_step, ev_inv)``: per run its payload events in step order (padded with step -1)
    and ``1 / (m_v + payload)`` after each, as :class:`wmr.plants.base.Plant` applies them."""
    n_ev = max((len(sc.events) for sc in scenarios), default=0)
    ev_step = np.full((len(scenarios), max(n_ev, 1)), -1, dtype=np.int64)
    ev_inv = np.zeros((len(scenarios), max(n_ev, 1)))
    for i, (sc, r) in enumerate(zip(scenarios, robots, strict=True)):
        sched = sorted(
            ((int(math.ceil(e.time / dt - 1e-9)), float(e.mass)) for e in sc.events),
            key=lambda ev: ev[0],
        )
        payload = 0.0
        for e, (step, mass) in enumerate(sched):
            payload += mass
            ev_step[i, e] = step
            ev_inv[i, e] = 1.0 / (r.m_v + payload)
    return ev_step, ev_inv


def signal_tables(scenarios):
    """``(sig, sines, n_sin, polys, n_poly)``: ``sig[ch, i]``, the table row of run i's
    channel ch (0 = v, 1 = omega; equal channels share a row), and per row its sinusoid
    terms ``(A, w, phi)`` and switched terms ``(c, t0, degree)``, counted."""
    rows: dict = {}
    sig = np.zeros((2, len(scenarios)), dtype=np.int64)
    for i, sc in enumerate(scenarios):
        for ch, channel in enumerate(split_channels(sc.disturbances)):
            key = (tuple(channel._sin), tuple(channel._poly))
            sig[ch, i] = rows.setdefault(key, len(rows))
    n = len(rows)
    max_sin = max([len(s) for s, _ in rows] + [1])
    max_poly = max([len(p) for _, p in rows] + [1])
    sines = np.zeros((n, max_sin, 3))
    polys = np.zeros((n, max_poly, 3))
    n_sin = np.zeros(n, dtype=np.int64)
    n_poly = np.zeros(n, dtype=np.int64)
    for (s, p), row in rows.items():
        n_sin[row], n_poly[row] = len(s), len(p)
        if s:
            sines[row, : len(s)] = s
        if p:
            polys[row, : len(p)] = p
    return sig, sines, n_sin, polys, n_poly


def controller_metadata(sc) -> dict:
    """The ``controller`` metadata of ``sc``'s paper controller, as
    :meth:`wmr.control.paper_controller.PaperController.metadata` records it."""
    out = {"name": "paper", "observer": sc.observer.kind, "anti_windup": sc.controller.anti_windup}
    if sc.controller.aware:
        out["allocation"] = sc.controller.allocation
    if sc.mode == "trajectory":
        out["law"] = sc.tracking.law
    return out
