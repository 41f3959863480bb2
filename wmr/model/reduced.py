"""The ideal model's parameters ``(m_v, m_w, r, R, d)`` computed from a compiled model, the
single source of truth (docs/design.md "Notation and the reduced model"): ``S^T M S`` with S the
rolling-without-slipping
Jacobian."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from wmr.errors import ConfigError
from wmr.model.compose import initial_qpos
from wmr.model.names import _free_joint, _names_for, wheel_radius
from wmr.scenario.params import RobotParams


def rolling_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """S (nv x 2): qvel = S [v, omega] under rolling without slipping, at ``data``'s pose.

    v [m/s] is P's velocity along the heading, omega [rad/s] the yaw rate. Free joint: linear
    velocity of the free body's origin in the world frame, angular velocity in its body frame
    (MuJoCo's convention). Wheel rates make each tyre's ground contact point stand still.
    Needs ``mj_kinematics`` (or ``mj_forward``) on ``data``.
    """
    names = _names_for(model)
    j = _free_joint(model, names)
    dof = model.jnt_dofadr[j]
    body = model.jnt_bodyid[j]
    p = data.site(names.site_p).xpos
    heading = data.site(names.site_p).xmat.reshape(3, 3)[:, 0].copy()
    heading[2] = 0.0
    heading /= np.linalg.norm(heading)
    z = np.array([0.0, 0.0, 1.0])
    S = np.zeros((model.nv, 2))
    S[dof : dof + 3, 0] = heading
    S[dof : dof + 3, 1] = np.cross(z, data.xpos[body] - p)
    S[dof + 3 : dof + 6, 1] = data.xmat[body].reshape(3, 3).T @ z
    r = wheel_radius(model)
    for jn, bn in (
        (names.wheel_right_joint, names.wheel_right_body),
        (names.wheel_left_joint, names.wheel_left_body),
    ):
        jid = model.joint(jn).id
        centre = data.xpos[model.body(bn).id]
        axis = data.xaxis[jid]
        contact_arm = -r * z  # wheel centre -> ground contact point
        gain = np.cross(axis, contact_arm) @ heading  # contact velocity per unit joint rate
        # velocity of the wheel centre due to (v, omega): v heading + omega z x (c - p)
        for k, vc in enumerate((heading, np.cross(z, centre - p))):
            S[model.jnt_dofadr[jid], k] = -(vc @ heading) / gain
    return S


def reduced_inertia(model: mujoco.MjModel, *, coupling_tol: float = 1e-6) -> RobotParams:
    """The ideal model's parameters computed from the compiled model (single source of truth).

    ``[m_v, m_vw; m_vw, m_w] = S^T M S`` at the home pose (M from ``mj_fullM``, S from
    :func:`rolling_jacobian`); r from the tyre collision sphere, R from the wheel body
    positions, d from the robot's COM relative to P along the heading. Raises ConfigError if
    the channels couple (``|m_vw| > coupling_tol sqrt(m_v m_w)``: a lateral COM offset).
    Works on the composed scene and on robot.xml / scene.xml.
    """
    names = _names_for(model)
    data = mujoco.MjData(model)
    data.qpos[:] = initial_qpos(model)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    S = rolling_jacobian(model, data)
    Mbar = S.T @ M @ S
    m_v, m_w, m_vw = float(Mbar[0, 0]), float(Mbar[1, 1]), float(Mbar[0, 1])
    if abs(m_vw) > coupling_tol * math.sqrt(m_v * m_w):
        raise ConfigError(
            f"model: v and omega couple (S^T M S off-diagonal {m_vw:.3g}); the "
            "decoupled model (12)-(13) needs the COM on the robot's x axis"
        )
    p = data.site(names.site_p).xpos
    heading = data.site(names.site_p).xmat.reshape(3, 3)[:, 0]
    root = model.jnt_bodyid[_free_joint(model, names)]
    d = float((data.subtree_com[root] - p) @ heading)
    wr = data.xpos[model.body(names.wheel_right_body).id]
    wl = data.xpos[model.body(names.wheel_left_body).id]
    R = 0.5 * float(np.linalg.norm(wl - wr))
    return RobotParams(m_v=m_v, m_w=m_w, r=wheel_radius(model), R=R, d=d)
