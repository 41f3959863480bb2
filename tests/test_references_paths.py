"""The trajectory references beyond the circle (wmr.scenario.paths, issue 18 item 1): exact
derivatives against finite differences, the unicycle constraint, the spline's speed profile and its
limits, tracking on both plants, the TOML round trip and bad input through the CLI."""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from wmr import cli, loop
from wmr import scenario as S
from wmr.errors import ConfigError
from wmr.scenario import presets
from wmr.scenario.paths import LemniscateReference, SineReference
from wmr.scenario.references import CircleReference
from wmr.scenario.spline_paths import CsvReference, SplineReference

SPLINE = presets.get("tuned-spline").reference


def _csv(tmp_path, text, name="p.csv"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _refs(tmp_path):
    t = np.linspace(0.0, 12.0, 13).tolist()
    rows = "\n".join(f"{a!r},{2.0 * math.sin(a / 4.0)!r},{math.cos(a / 3.0)!r}" for a in t)
    return {
        "lemniscate": LemniscateReference(a=2.0, period=30.0),
        "sine": SineReference(amplitude=1.0, wavelength=8.0, vx=0.5),
        "spline": SPLINE,
        "csv-xy": CsvReference(file=_csv(tmp_path, "x,y\n0,0\n3,1\n6,-1\n9,0\n", "xy.csv")),
        "csv-txy": CsvReference(file=_csv(tmp_path, "t,x,y\n" + rows, "txy.csv")),
        "circle": CircleReference(v=2.0, omega=1.0),
    }


# The spline's tangential acceleration is piecewise constant (constant on each grid cell of the
# profile): the derivatives are checked at times well inside a cell, and the central difference's
# step H spans no cell boundary there (cells last >= 1e-3 s at <= 1 m/s over 1/64 of a >= 3 m
# waypoint interval, i.e. >= 0.047 m of arc).
H = 1e-5  # [s]
# Central differences err by H^2/6 f''' (~1e-10 for |f'''| <= 10 here) plus round-off eps |f| / H
# (~2e-16 * 20 / 1e-5 = 4e-10): 1e-7 absolute bounds both with a 100x margin.
TOL = 1e-7


def _times(ref):
    duration = getattr(ref, "duration", 30.0)
    return [duration * f for f in (0.013, 0.21, 0.377, 0.5031, 0.77, 0.9413)]


@pytest.mark.parametrize("name", ["lemniscate", "sine", "spline", "csv-xy", "csv-txy", "circle"])
def test_derivatives_agree_with_central_differences_and_the_unicycle(tmp_path, name):
    ref = _refs(tmp_path)[name]
    for t in _times(ref):
        if isinstance(ref, (SplineReference, CsvReference)) and name != "csv-txy":
            p = ref._p if isinstance(ref, SplineReference) else ref._impl._p
            i = np.searchsorted(p["t"], t) - 1
            t = 0.5 * (p["t"][i] + p["t"][i + 1])  # mid-cell: no boundary within H
        lo, mid, hi = ref.state(t - H), ref.state(t), ref.state(t + H)
        x, y, th, v, w, dv, dw = mid
        d = [(b - a) / (2.0 * H) for a, b in zip(lo, hi, strict=True)]
        # the unicycle: x' = v cos theta, y' = v sin theta, theta' = omega
        assert d[0] == pytest.approx(v * math.cos(th), abs=TOL), (name, t)
        assert d[1] == pytest.approx(v * math.sin(th), abs=TOL), (name, t)
        assert d[2] == pytest.approx(w, abs=TOL), (name, t)
        # the rates fed forward: v_r' and omega_r'
        assert d[3] == pytest.approx(dv, abs=TOL), (name, t)
        assert d[4] == pytest.approx(dw, abs=TOL), (name, t)
        assert v > 0.0  # forwards, never stopped before the end
        assert ref.motion(t) == mid[:5] and ref.pose(t) == mid[:3]


def test_heading_is_continuous_over_laps():
    lem = LemniscateReference(a=2.0, period=30.0)
    states = np.array([lem.state(t) for t in np.arange(0.0, 90.0, 0.01)])
    th, w_max = states[:, 2], np.abs(states[:, 4]).max()
    # 0.01 s turns the heading by at most |omega|max 0.01 s (~7e-3 rad; 1 % for the sampling of
    # omega); a branch jump would be 2 pi
    assert np.abs(np.diff(th)).max() <= 1.01 * w_max * 0.01
    assert th.min() >= -1.25 * math.pi - 1e-12 and th.max() <= 0.25 * math.pi + 1e-12
    assert lem.pose(0.0) == (0.0, 0.0, math.pi / 4)  # the crossing point, heading pi/4
    assert lem.pose(30.0)[:2] == pytest.approx((0.0, 0.0), abs=1e-12)  # one lap a period


def test_speed_profile_respects_its_limits_and_reaches_the_end():
    ref = SPLINE
    p = ref._p
    v, a, t = np.array(p["v"]), np.array(p["a"]), np.array(p["t"])
    rel = 1e-12  # round-off of the passes' square roots and differences
    assert v.max() <= ref.v_max * (1 + rel)
    assert np.abs(a).max() <= ref.a_max * (1 + rel)
    # lateral acceleration at the grid points and the cells' midpoints (v^2 linear in s)
    assert (v**2 * p["kappa"]).max() <= ref.a_lat_max * (1 + rel)
    vmid2 = 0.5 * (v[1:] ** 2 + v[:-1] ** 2)
    assert (vmid2 * p["kappa_mid"]).max() <= ref.a_lat_max * (1 + rel)
    # and it is time-optimal-ish: one of the limits binds at every grid point
    kmax = np.array(p["kappa"])
    kmax[:-1] = np.maximum(kmax[:-1], p["kappa_mid"])
    kmax[1:] = np.maximum(kmax[1:], p["kappa_mid"])
    cap = np.minimum(ref.v_max, np.sqrt(ref.a_lat_max / kmax))
    full = np.isclose(np.abs(a), ref.a_max, rtol=1e-9, atol=0)
    binds = np.isclose(v, cap, rtol=1e-9, atol=0) | np.r_[full, True] | np.r_[True, full]
    assert binds.all()
    # v(t) from the cells' constant accelerations is the profile's v at each grid point
    assert np.allclose(v[:-1] + a * np.diff(t), v[1:], rtol=0, atol=1e-12)
    # it starts at rest, ends at rest on the last waypoint and stands still after it
    end = ref.state(ref.duration)
    assert v[0] == 0.0 and v[-1] == 0.0
    assert end[:2] == pytest.approx(ref.waypoints[-1], abs=1e-12) and end[3:] == (0.0,) * 4
    assert ref.state(ref.duration + 100.0) == end
    assert ref.state(0.0)[:2] == ref.waypoints[0]
    # every waypoint is passed (the spline interpolates them)
    xy = np.array([ref.pose(s)[:2] for s in np.linspace(0.0, ref.duration, 20001)])
    for w in ref.waypoints:
        assert np.hypot(*(xy - w).T).min() < 2e-3  # 20001 samples over ~21 s at <= 1 m/s


def test_a_start_speed_the_limits_forbid_is_refused_naming_it():
    pts = ((0.0, 0.0), (1.0, 0.0), (2.0, 0.0))
    with pytest.raises(ConfigError) as e:
        SplineReference(waypoints=pts, v_max=1.0, v_start=1.5)
    assert str(e.value) == (
        "reference.v_start: 1.5 m/s exceeds the 1 m/s that v_max and a_lat_max allow at the "
        "first waypoint"
    )
    with pytest.raises(ConfigError) as e:  # 2 m of path cannot stop 1 m/s at 0.1 m/s^2
        SplineReference(waypoints=pts, v_max=1.0, a_max=0.1, v_start=1.0)
    assert str(e.value) == (
        "reference.v_start: 1.0 m/s cannot brake in time for the path (at most 0.632456 m/s "
        "under a_max and a_lat_max)"
    )


# --- tracking on both plants ---------------------------------------------------------------


@pytest.mark.parametrize("name", presets.PATH_PRESETS)
def test_tuned_paper_controller_tracks_each_path_preset_on_the_ideal_plant(name):
    sc = presets.get(name)
    tr = loop.run(sc, "ideal")
    err = np.hypot(tr["x_e"], tr["y_e"])
    # measured: final 3.6 mm (lemniscate), 2.7 mm (sine), 1.9 mm (spline) from a 0.36 m start
    # error against the paper's disturbance; 1 cm bounds them with a margin of 2.8x or more
    assert err[0] == pytest.approx(math.hypot(0.3, 0.2), rel=1e-12)
    assert err[-1] < 0.01, name
    assert abs(tr["theta_e"][-1]) < 0.02, name  # measured at most 7e-3 rad
    # the motors never clip: the 1.5 N m limit of the tuned presets is not what tracks
    assert np.abs(tr["tau_r"]).max() < 1.5 and np.abs(tr["tau_l"]).max() < 1.5


@pytest.mark.parametrize("name", presets.PATH_PRESETS)
def test_tuned_paper_controller_tracks_each_path_preset_on_mujoco(name):
    pytest.importorskip("mujoco")
    sc = presets.get(name).with_duration(15.0)  # short: the error settles within ~10 s
    tr = loop.run(sc, "mujoco")
    err = np.hypot(tr["x_e"], tr["y_e"])
    assert err[-1] < MUJOCO_BOUND[name], (name, err[-1])
    assert abs(tr["theta_e"][-1]) < 0.02, name  # measured at most 8e-3 rad


# measured final position errors after 15 s on MuJoCo: 5.8 mm (lemniscate), 6.4 mm (sine),
# 1.9 mm (spline; from rest); 1.5 cm bounds them with a margin of 2.3x or more
MUJOCO_BOUND = {"tuned-lemniscate": 0.015, "tuned-sine": 0.015, "tuned-spline": 0.015}


def test_a_batch_of_other_references_is_compiled_and_equals_single():
    from wmr import batch

    sc = presets.get("tuned-sine").with_duration(1.0)
    scs = [sc, replace(sc, reference=replace(sc.reference, amplitude=0.5))]
    res = batch.run(scs, "ideal", keep_traces="all")
    assert res.engine == "vectorized"  # read from their tables (tests/test_kernel_references.py)
    for i, s in enumerate(scs):
        single = loop.run(s, "ideal")
        for k in ("x", "y", "theta", "x_e", "y_e", "theta_e", "tau_r", "tau_l"):
            assert np.array_equal(res.traces[i][k], single[k]), k


def test_the_continuous_model_takes_the_new_references():
    from wmr.analysis.continuous import solve
    from wmr.plants import make_plant

    sc = presets.get("tuned-lemniscate").with_duration(2.0)
    tr = solve(sc, make_plant("ideal", sc).robot)
    sampled = loop.run(sc, "ideal")
    # the sampled loop at 1 kHz is within a few mm of the continuous one after 2 s
    assert abs(tr["x_e"][-1] - sampled["x_e"][-1]) < 5e-3


# --- TOML ------------------------------------------------------------------------------------


def test_toml_round_trip_of_each_kind(tmp_path):
    base = presets.get("tuned-circle")
    for name, ref in _refs(tmp_path).items():
        sc = replace(base, reference=ref)
        text = S.dumps(sc)
        back = S.from_dict(tomllib.loads(text))
        assert back == sc and S.dumps(back) == text, name
        if name != "circle":
            assert f'kind = "{ref.kind}"' in text
    # the circle's table is as before: no kind key
    assert "kind" not in S.to_dict(base)["reference"]


def test_a_relative_csv_file_is_relative_to_the_scenario_file(tmp_path):
    (tmp_path / "sub").mkdir()
    _csv(tmp_path / "sub", "x,y\n0,0\n3,1\n6,0\n")
    d = S.to_dict(presets.get("tuned-circle"))
    d["reference"] = {"kind": "csv", "file": "p.csv", "v_max": 0.8}
    sc = S.from_dict(d, tmp_path / "sub")
    assert sc.reference.file == str((tmp_path / "sub" / "p.csv").resolve())
    assert sc.reference._impl.v_max == 0.8 and sc.reference._impl.a_max == 0.5


# --- bad input through the CLI ------------------------------------------------------------------


def _bad(tmp_path, capsys, reference: dict):
    path = tmp_path / "bad.toml"
    # the bad [reference] table written by hand into a good scenario (dumps builds nothing bad)
    lines = [f"{k} = {S._toml_value(v)}" for k, v in reference.items()]
    text = S.dumps(presets.get("tuned-circle").with_duration(0.1))
    head, tail = text.split("[reference]\n", 1)
    tail = tail.split("\n\n", 1)[1]
    path.write_text(head + "[reference]\n" + "\n".join(lines) + "\n\n" + tail)
    out = tmp_path / "out"
    rc = cli.main(["run", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert not out.exists()  # nothing written
    assert len(err.splitlines()) == 1
    return err.strip()


@pytest.mark.parametrize(
    ("reference", "message"),
    [
        (
            {"kind": "spiral"},
            "wmr: error: reference.kind: 'spiral' is not one of 'circle', 'lemniscate', "
            "'sine', 'spline', 'csv'",
        ),
        (
            {"kind": "lemniscate", "radius": 2.0},
            "wmr: error: reference.radius: unknown key; valid keys: kind, a, period "
            "(of kind 'lemniscate')",
        ),
        ({"kind": "sine", "vx": -1.0}, "wmr: error: reference.vx: must be > 0, got -1.0"),
        (
            {"kind": "spline", "waypoints": [[0.0, 0.0], [2.0, 0.0]], "v_start": 3.0},
            "wmr: error: reference.v_start: 3.0 m/s exceeds the 1 m/s that v_max and "
            "a_lat_max allow at the first waypoint",
        ),
        (
            {"kind": "spline", "waypoints": [[0.0, 0.0], [2.0, 0.0]], "a_max": 0.0},
            "wmr: error: reference.a_max: must be > 0, got 0.0",
        ),
        (
            {"kind": "spline", "waypoints": [[0.0, 0.0], [0.0, 0.0]]},
            "wmr: error: reference.waypoints[1]: repeats point 0 [0.0, 0.0]; drop it",
        ),
    ],
)
def test_bad_reference_is_one_line_exit_2_nothing_written(tmp_path, capsys, reference, message):
    assert _bad(tmp_path, capsys, reference) == message


def test_bad_csv_files_are_one_line_exit_2(tmp_path, capsys):
    missing = str(tmp_path / "none.csv")
    assert _bad(tmp_path, capsys, {"kind": "csv", "file": missing}) == (
        f"wmr: error: reference.file: cannot read {missing!r}: No such file or directory"
    )
    cols = _csv(tmp_path, "a,b\n0,0\n1,1\n")
    assert _bad(tmp_path, capsys, {"kind": "csv", "file": cols}) == (
        f"wmr: error: reference.file: {cols!r} has columns a,b; expected a header x,y or t,x,y"
    )
    unsorted = _csv(tmp_path, "t,x,y\n0,0,0\n2,1,0\n1.5,2,0\n", "u.csv")
    assert _bad(tmp_path, capsys, {"kind": "csv", "file": unsorted}) == (
        f"wmr: error: reference.file: {unsorted!r} line 4: t = 1.5 after 2.0; t must be "
        f"strictly increasing"
    )
    timed = _csv(tmp_path, "t,x,y\n0,0,0\n1,1,0\n2,2,0\n", "t.csv")
    assert _bad(tmp_path, capsys, {"kind": "csv", "file": timed, "v_max": 1.0}) == (
        "wmr: error: reference.v_max: the file's t column sets the timing; drop v_max "
        "(or give x,y columns to have a speed profile)"
    )
