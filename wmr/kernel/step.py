"""The parts of a control step every compiled plant's loop shares (:mod:`wmr.kernel.loop`,
:mod:`wmr.kernel.mujoco_loop`): the reference and the pose error the controller is given, and
the recording of the loop's and the controller's signals (:mod:`wmr.loop`'s order)."""

from __future__ import annotations

from wmr.kernel.geometry import arc_step, pose_error
from wmr.kernel.jit import njit


@njit(inline="always")
def reference(traj, ref, i, t, x, y, th):
    """Run ``i``'s reference at ``t`` [s] for the pose ``(x, y, th)``: ``(m1, .., m5, x_r, y_r,
    th_r, x_e, y_e, th_e)``, the controller's ``m1..m5`` (:func:`wmr.kernel.controller.control`)
    then the reference pose and the pose error of eq. 32 (zero in velocity mode)."""
    if traj:
        v_r = ref[3, i]
        w_r = ref[4, i]
        x_r, y_r, th_r = arc_step(ref[0, i], ref[1, i], ref[2, i], v_r * t, w_r * t)
        x_e, y_e, th_e = pose_error(x, y, th, x_r, y_r, th_r)
        return x_e, y_e, th_e, v_r, w_r, x_r, y_r, th_r, x_e, y_e, th_e
    m3 = ref[2, i]
    m4 = ref[3, i]
    return ref[0, i] + m3 * t, ref[1, i] + m4 * t, m3, m4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@njit(inline="always")
def record(
    out,
    j,
    t,
    x,
    y,
    th,
    v,
    w,
    tau_r,
    tau_l,
    u_r,
    u_l,
    d_v,
    d_w,
    traj,
    ref_pose,
    err,
    noisy,
    v_m,
    w_m,
    base_noise,
    base_ctrl,
    n_ctrl,
    s,
    i,
):
    """Sample ``j`` of the kept run ``i`` into its rows ``out``: the loop's signals (the
    plant's ``v, w``; ``u``: the applied torques), in trajectory mode ``ref_pose`` and ``err``
    (3-tuples), with noise what the controller measured ``v_m, w_m``, then the first
    ``n_ctrl`` rows of the controller's state ``s`` from row ``base_ctrl``."""
    out[0, j] = t
    out[1, j] = x
    out[2, j] = y
    out[3, j] = th
    out[4, j] = v
    out[5, j] = w
    out[6, j] = tau_r
    out[7, j] = tau_l
    out[8, j] = u_r
    out[9, j] = u_l
    out[10, j] = d_v
    out[11, j] = d_w
    if traj:
        out[12, j] = ref_pose[0]
        out[13, j] = ref_pose[1]
        out[14, j] = ref_pose[2]
        out[15, j] = err[0]
        out[16, j] = err[1]
        out[17, j] = err[2]
    if noisy:
        out[base_noise, j] = v_m
        out[base_noise + 1, j] = w_m
    for row in range(n_ctrl):
        out[base_ctrl + row, j] = s[row, i]
