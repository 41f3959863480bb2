"""The CSV log of wmr.identify.log: the exporter from a trace round-trips exactly, and every bad
log is one line naming the field, exit 2, nothing written (the house rule for bad input)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr import cli, loop
from wmr.identify import log as L
from wmr.identify.excitation import excitation_scenario

SIGNALS = ("t", "tau_r", "tau_l", "wheel_speed_r", "wheel_speed_l", "gyro_z")


@pytest.fixture(scope="module")
def trace():
    return loop.run(excitation_scenario("short", "chirp", duration=0.2), "ideal")


def test_trace_to_csv_and_back_is_exact(trace, tmp_path):
    """17 significant digits: every float64 reads back to the same bits."""
    log = L.from_trace(trace)
    back = L.read_csv(L.write_csv(log, tmp_path / "a.csv"))
    for k in SIGNALS:
        assert np.array_equal(getattr(log, k), getattr(back, k)), k
    assert all(np.array_equal(a, b) for a, b in zip(log.pose, back.pose, strict=True))
    assert (back.wheel_radius, back.half_track, back.name) == (0.052, 0.153, "short")
    # the exporter's wheel speeds are the measured motion's: v back from them to round-off
    # (two float operations each way: a few ulps of 0.1 m/s)
    assert np.allclose(back.v, trace["v"], rtol=0, atol=1e-15)
    assert np.array_equal(back.gyro_z, trace["omega"])
    assert np.array_equal(back.tau_r, trace["tau_r_applied"])


def test_encoder_counts_become_wheel_speeds(tmp_path):
    """Counts of a wheel turning at 3 rad/s (1024 counts/rev): central differences of a linear
    ramp are exact up to the counts' rounding in the text (17 digits: ~1e-13 rad/s)."""
    t = np.arange(40) * 0.01
    counts = 3.0 * t * 1024 / (2 * math.pi)
    rows = "\n".join(
        f"{a!r},0,0,{c!r},{c!r},0" for a, c in zip(t.tolist(), counts.tolist(), strict=True)
    )
    p = tmp_path / "enc.csv"
    p.write_text(
        "# wmr-log 1\n# wheel_radius [m] = 0.05\n# half_track [m] = 0.15\n# counts_per_rev = 1024\n"
        "time [s],tau_r [N m],tau_l [N m],encoder_r [counts],encoder_l [counts],gyro_z [rad/s]\n"
        + rows
        + "\n"
    )
    log = L.read_csv(p)
    assert np.allclose(log.wheel_speed_r, 3.0, rtol=0, atol=1e-9)
    assert np.allclose(log.v, 0.15, rtol=0, atol=1e-10)


GOOD_HEAD = "# wmr-log 1\n# wheel_radius [m] = 0.052\n# half_track [m] = 0.153\n"
GOOD_COLS = (
    "time [s],tau_r [N m],tau_l [N m],wheel_speed_r [rad/s],wheel_speed_l [rad/s],gyro_z [rad/s]"
)


def _rows(n=25, dt=0.001):
    return [f"{k * dt!r},0.5,0.4,{0.1 * k},{0.1 * k},0.01" for k in range(n)]


def _bad(rows=None, head=GOOD_HEAD, cols=GOOD_COLS):
    rows = _rows() if rows is None else rows
    return head + cols + "\n" + "\n".join(rows) + "\n"


def _swap(rows, i, j):
    rows = list(rows)
    rows[i], rows[j] = rows[j], rows[i]
    return rows


# file lines: 1 magic, 2-3 header, 4 columns, 5.. data (row k at line 5 + k)
BAD = {
    "missing gyro": (
        _bad(
            cols=GOOD_COLS.replace(",gyro_z [rad/s]", ""),
            rows=[r.rsplit(",", 1)[0] for r in _rows()],
        ),
        "gyro_z: missing column 'gyro_z [rad/s]'",
    ),
    "missing tau_l": (
        _bad(
            cols="time [s],tau_r [N m],wheel_speed_r [rad/s],wheel_speed_l [rad/s],gyro_z [rad/s]",
            rows=[",".join(r.split(",")[:2] + r.split(",")[3:]) for r in _rows()],
        ),
        "tau_l: missing column 'tau_l [N m]' (wheel commands)",
    ),
    "no commands": (
        _bad(
            cols="time [s],wheel_speed_r [rad/s],wheel_speed_l [rad/s],gyro_z [rad/s]",
            rows=[",".join(r.split(",")[:1] + r.split(",")[3:]) for r in _rows()],
        ),
        "tau_r: missing column 'tau_r [N m]' (wheel commands: tau_r [N m], tau_l [N m] or "
        "u_r [V], u_l [V])",
    ),
    "unsorted time": (
        _bad(_swap(_rows(), 6, 7)),
        "time: not increasing at line 12 (0.006 s after 0.007 s)",
    ),
    "repeated time": (
        _bad(_rows()[:8] + _rows()[7:]),
        "time: not increasing at line 13 (0.007 s after 0.007 s)",
    ),
    "gap": (
        _bad(_rows(40)[:10] + _rows(40)[13:]),
        "time: gap of 0.004 s at line 15 (sample period 0.001 s)",
    ),
    "wrong unit": (
        _bad(cols=GOOD_COLS.replace("gyro_z [rad/s]", "gyro_z [deg/s]")),
        "gyro_z: unit [deg/s], expected [rad/s]",
    ),
    "wrong torque unit": (
        _bad(cols=GOOD_COLS.replace("tau_r [N m]", "tau_r [N cm]")),
        "tau_r: unit [N cm], expected [N m]",
    ),
    "no unit": (
        _bad(cols=GOOD_COLS.replace("time [s]", "time")),
        "time: no unit; write the column as 'time [s]'",
    ),
    "unknown column": (
        _bad(cols=GOOD_COLS + ",temp [C]", rows=[r + ",20" for r in _rows()]),
        "temp: unknown column; columns: time, tau_r, tau_l, u_r, u_l, wheel_speed_r, "
        "wheel_speed_l, encoder_r, encoder_l, gyro_z, x, y, theta",
    ),
    "not a number": (
        _bad(_rows()[:3] + ["0.003,0.5,0.4,abc,0.3,0.01"] + _rows()[4:]),
        "wheel_speed_r: line 8: 'abc' is not a number",
    ),
    "nan": (
        _bad(_rows()[:3] + ["0.003,0.5,nan,0.3,0.3,0.01"] + _rows()[4:]),
        "tau_l: line 8: nan is not finite",
    ),
    "short row": (
        _bad(_rows()[:3] + ["0.003,0.5,0.4,0.3,0.3"] + _rows()[4:]),
        "gyro_z: line 8: 5 cells, the column row has 6",
    ),
    "no geometry": (
        _bad(head="# wmr-log 1\n# half_track [m] = 0.153\n"),
        "wheel_radius: missing header line '# wheel_radius [m] = ...'",
    ),
    "geometry in mm": (
        _bad(head="# wmr-log 1\n# wheel_radius [mm] = 52\n# half_track [m] = 0.153\n"),
        "wheel_radius: header line 2: [mm], expected [m]",
    ),
    "no magic": (
        _bad(head=GOOD_HEAD[12:]),
        "log: 'bad.csv' does not start with the line '# wmr-log 1'",
    ),
    "too short": (_bad(_rows(5)), "time: 5 samples; a log needs at least 20"),
    "half a pose": (
        _bad(cols=GOOD_COLS + ",x [m],y [m]", rows=[r + ",0,0" for r in _rows()]),
        "theta: missing column 'theta [rad]' (the pose is x, y, theta)",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
@pytest.mark.parametrize("command", ["identify", "replay"])
def test_bad_log_is_one_line_exit_2_nothing_written(case, command, tmp_path, monkeypatch, capsys):
    text, message = BAD[case]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.csv").write_text(text)
    rc = cli.main([command, "bad.csv", "--out", "out"])
    out, err = capsys.readouterr()
    assert rc == 2
    assert err == f"wmr: error: {message}\n"
    assert out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_the_good_log_of_the_bad_cases_is_good(tmp_path):
    """The bad cases differ from a log that reads (so each fails for its own reason)."""
    (tmp_path / "good.csv").write_text(_bad())
    log = L.read_csv(tmp_path / "good.csv")
    assert len(log.t) == 25 and log.pose is None


def test_input_that_is_neither_a_run_nor_a_log(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty").mkdir()
    for spec, message in (
        ("nope.csv", "input: 'nope.csv' is neither a run directory nor a CSV log file"),
        ("empty", "input: 'empty' is a directory without trace.npz (not a run)"),
    ):
        assert cli.main(["identify", spec]) == 2
        assert capsys.readouterr().err == f"wmr: error: {message}\n"
    assert [p.name for p in tmp_path.iterdir()] == ["empty"]
