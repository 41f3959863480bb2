"""wmr.batch.record: a kept run's derived signals are the closed forms of its single run
(assemble)."""

from __future__ import annotations

import numpy as np

from wmr.batch.record import assemble


class _Robot:
    m_v, m_w = 9.5, 0.45


def test_assemble_derives_encoder_odometry_slip_and_delta():
    rng = np.random.default_rng(5)
    keys = ["t", "v_body", "omega_body", "wheel_speed_r", "wheel_speed_l"]
    keys += ["d_v", "d_w", "v_ref_rate", "omega_ref_rate"]
    sig = {k: rng.normal(size=50) for k in keys}
    meta = {"scenario": "a"}
    tr = assemble(sig, _Robot, meta, (0.05, 0.2))
    assert tr.meta is meta
    assert tr.names == (*keys, "v_enc", "omega_enc", "slip_v", "slip_w", "delta_v", "delta_w")
    wr, wl = sig["wheel_speed_r"], sig["wheel_speed_l"]
    assert np.array_equal(tr["v_enc"], 0.05 * (wr + wl))
    assert np.array_equal(tr["omega_enc"], 0.2 * (wr - wl))
    assert np.array_equal(tr["slip_v"], sig["v_body"] - 0.05 * (wr + wl))
    assert np.array_equal(tr["slip_w"], sig["omega_body"] - 0.2 * (wr - wl))
    assert np.array_equal(tr["delta_v"], sig["d_v"] + 9.5 * sig["v_ref_rate"])
    assert np.array_equal(tr["delta_w"], sig["d_w"] + 0.45 * sig["omega_ref_rate"])
    assert all(tr[k] is sig[k] for k in keys)  # the recorded signals, as they are
    plain = assemble({k: sig[k] for k in keys[:1] + keys[5:]}, _Robot, meta)
    assert plain.names == ("t", *keys[5:], "delta_v", "delta_w")
