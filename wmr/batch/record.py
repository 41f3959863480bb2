"""A kept run's trace from the compiled loop's recorded samples: the signals its single run
derives after the run (the encoder odometry and slip on MuJoCo, the lumped disturbance), and
its metadata as its single run stores it (:func:`run_meta`).

Every run's metrics are accumulated by the compiled loop itself (:mod:`wmr.kernel.metrics`)."""

from __future__ import annotations

from wmr.trace import Trace


def assemble(signals: dict, robot, meta: dict, encoders=None) -> Trace:
    """A kept run's :class:`~wmr.trace.Trace`, with the derived signals of its single run:
    on MuJoCo (``encoders`` = ``(r / 2, r / (2 R))``) the encoder odometry and slip, then the
    lumped disturbance ``delta = d + m v_d'`` of the velocity loop."""
    out = dict(signals)
    if encoders is not None:
        half_r, r_over_2R = encoders
        wr, wl = out["wheel_speed_r"], out["wheel_speed_l"]
        out["v_enc"] = half_r * (wr + wl)
        out["omega_enc"] = r_over_2R * (wr - wl)
        out["slip_v"] = out["v_body"] - out["v_enc"]
        out["slip_w"] = out["omega_body"] - out["omega_enc"]
    out["delta_v"] = out["d_v"] + robot.m_v * out["v_ref_rate"]
    out["delta_w"] = out["d_w"] + robot.m_w * out["omega_ref_rate"]
    return Trace(out, meta)


def run_meta(sc, robot, ctrl_meta: dict, plant_meta: dict) -> dict:
    """Run metadata, as :func:`wmr.loop.run` stores it."""
    from wmr.trace.finish import run_metadata

    return run_metadata(sc, robot, sc.actuator.build(), sc.steps, ctrl_meta, plant_meta)
