"""The compiled controller (wmr.kernel.controller) is the scalar one bit for bit: for every
observer, both laws and each anti-windup variant (either allocation), with randomized gains,
bandwidths, robots, limits and measurements (hypothesis), every step's torques and every
recorded signal of the kernel equal :class:`wmr.control.paper_controller.PaperController`'s
(and :func:`wmr.control.anti_windup.build`'s), through two episodes (a reset restarts every
state)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr.api import Measurement
from wmr.control.paper_controller import PaperController
from wmr.kernel import controller as KC
from wmr.kernel import pack
from wmr.scenario import presets
from wmr.scenario.params import ObserverParams, RobotParams

COMBOS = [
    (mode, obs, aw, alloc, law)
    for mode in ("velocity", "trajectory")
    for obs in ("dob", "none", "tde", "eso")
    for aw in ("none", "conditional", "back-calculation")
    for alloc in (("scale", "per-wheel") if aw != "none" else ("scale",))
    for law in (("paper", "kanayama") if mode == "trajectory" else ("paper",))
]
pos = st.floats(0.05, 20.0)


@pytest.mark.parametrize("combo", COMBOS, ids=["-".join(c) for c in COMBOS])
@settings(max_examples=5, deadline=None)
@given(
    kp=st.tuples(st.floats(0.0, 10.0), st.floats(0.0, 10.0)),
    kd=st.tuples(st.floats(0.0, 3.0), st.floats(0.0, 3.0)),
    gamma=st.tuples(pos, pos),
    band=st.tuples(st.floats(1.0, 80.0), st.floats(1.0, 80.0)),
    rho=st.tuples(pos, pos, pos),
    robot=st.tuples(
        st.floats(2.0, 20.0), st.floats(0.5, 10.0), st.floats(0.02, 0.1), st.floats(0.1, 0.3)
    ),
    limit=st.floats(0.05, 3.0),
    seed=st.integers(0, 2**16),
)
def test_the_kernel_is_the_scalar_controller_bit_for_bit(
    combo, kp, kd, gamma, band, rho, robot, limit, seed
):
    mode, obs, aw, alloc, law = combo
    base = presets.get("paper-circle" if mode == "trajectory" else "paper-velocity")
    sc = replace(
        base,
        gains=replace(base.gains, kp=kp, kd=kd),
        observer=ObserverParams(kind=obs, gamma=gamma, eso_bandwidth=band),
        tracking=replace(base.tracking, law=law, rho=rho),
        controller=replace(base.controller, anti_windup=aw, allocation=alloc),
        actuator=replace(base.actuator, torque_limit=limit),
    )
    nominal = RobotParams(m_v=robot[0], m_w=robot[1], r=robot[2], R=robot[3])
    act = sc.actuator.build()
    lo, hi = act.torque_range(0.0)
    c = pack.controller_params([sc], [nominal])
    s = np.zeros((KC.N_S, 1))
    codes = pack.structure_codes(sc)
    traj = mode == "trajectory"
    rng = np.random.default_rng(seed)
    ctl = PaperController(sc, nominal)
    arrays = {name: np.zeros(1) for name in ctl.signals}
    ctl.bind(arrays)
    for _ in range(2):  # two episodes
        m = Measurement(dt=sc.control_dt, robot=nominal, mode=mode, actuator=act)
        ta_r = ta_l = 0.0
        for k in range(40):
            m.v, m.omega = rng.normal(1.0, 0.5), rng.normal(0.0, 0.5)
            if traj:
                m.x_e, m.y_e = rng.normal(0.0, 1.0, 2)
                m.theta_e = 3e-5 if k % 7 == 3 else rng.normal(0.0, 1.0)  # sinc's Taylor side
                m.v_r, m.omega_r = rng.normal(1.5, 0.5), rng.normal(0.5, 0.5)
                ins = (m.x_e, m.y_e, m.theta_e, m.v_r, m.omega_r)
            else:
                m.v_ref, m.omega_ref = rng.normal(1.0, 0.2), rng.normal(0.3, 0.2)
                m.v_ref_rate, m.omega_ref_rate = rng.normal(0.0, 0.3, 2)
                ins = (m.v_ref, m.omega_ref, m.v_ref_rate, m.omega_ref_rate, 0.0)
            m.t, m.step = k * sc.control_dt, k
            m.tau_r_applied, m.tau_l_applied = ta_r, ta_l
            if k == 0:
                ctl.reset(m)
            want = ctl.compute(m)
            got = KC.control(*codes, traj, k == 0, c, s, 0, m.v, m.omega, *ins, ta_r, ta_l)
            assert got == want, (k, got, want)
            ctl.record(0)
            for row, name in enumerate(ctl.signals):
                assert s[row, 0] == arrays[name][0], (k, name)
            # what the torque source applies: the clip (sometimes not what was sent, so that
            # the aware variants' limited branch is taken)
            ta_r, ta_l = (min(max(x, lo), hi) for x in want)
