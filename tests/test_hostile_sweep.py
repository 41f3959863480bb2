"""A hostile but fair user against ``wmr sweep`` (issue 20, cases 4, 6 and 9).

4. Scenarios with plug-ins (an observer plug-in, a tracking-law plug-in, a controller plug-in)
   can be swept, over the built-in fields and over the plug-in's own ``params``; a key the
   scenario cannot hold (``observer.gamma`` of a plug-in observer) is the usual one-line error.
6. ``inf`` is a sweep value wherever the field takes it (``--grid`` lists, ``choice(...)``,
   ``sweep.toml``, ``--resume``), refused with the field's own message where it does not;
   ``nan`` is always refused; the results table holds ``inf`` as a float64.
9. A damaged resume state (a part truncated, empty, not Parquet, of another sweep or batch,
   a missing trace or manifest) is one line naming the file, exit 2, nothing written or
   removed, on ``--resume`` and on a plain rerun; ``--force`` starts over.

Everything runs in-process (``wmr.cli.main``) on the ideal plant for 0.05 s (50 control
steps): the checks are of which scenario each row ran and of what is on disk.
"""

from __future__ import annotations

import hashlib
import math
import re
import shutil
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest

pa = pytest.importorskip("pyarrow")
import pyarrow.csv as pcsv  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

from wmr import cli, loop  # noqa: E402
from wmr import scenario as S  # noqa: E402
from wmr.actuators import ActuatorSpec  # noqa: E402
from wmr.analysis import metrics  # noqa: E402
from wmr.errors import EXIT_BAD_INPUT, EXIT_INTERRUPTED  # noqa: E402
from wmr.scenario import presets  # noqa: E402
from wmr.sweep import keys as K  # noqa: E402
from wmr.sweep import results as R  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TYPE2 = ROOT / "examples" / "type2_dob.toml"
LOOKAHEAD = ROOT / "examples" / "lookahead_law.toml"
FAST = ["--duration", "0.05", "--workers", "1", "--no-figures"]
# batched runs equal single runs to 1e-12 relative (wmr.batch: bit for bit but for NumPy's
# arctan and the order of the metric sums, ~1e-16 x log(runs)); 1e-12 leaves that margin
REL = 1e-12
METRICS = ("rms_de_v", "rms_de_w", "final_abs_de_v")
HINT = (
    " (a field of a table the scenario lacks, such as arena.incline, must first be set in "
    "the scenario file)"
)


def _cli(capsys, *argv) -> tuple[int, str, str]:
    rc = cli.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _tree(root: Path) -> dict[str, str | None]:
    """Every path under ``root`` (hidden ones too) -> SHA-256 of a file, None for a directory."""
    return {
        str(p.relative_to(root)): None if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
    }


def _rows(out: Path) -> list[dict]:
    return pq.read_table(out / "results.parquet").to_pylist()


def _single(sc) -> dict:
    return metrics.compute(loop.run(sc, "ideal", progress=False))


def _assert_ran(row: dict, sc) -> None:
    want = _single(sc)
    for k in METRICS:
        assert math.isclose(row[k], want[k], rel_tol=REL, abs_tol=1e-300), (k, row[k], want[k])


def _edited(path: Path, edit) -> S.Scenario:
    """The scenario file at ``path`` with ``edit(data)`` applied to its parsed TOML: a
    scenario built without the sweep's own dict (wmr.sweep.keys)."""
    data = tomllib.loads(path.read_text())
    edit(data)
    return S.from_dict(data, path.parent)


# --- 4: scenarios with plug-ins ----------------------------------------------------------------


def test_an_observer_plugin_scenario_sweeps_its_params_and_the_builtin_fields(tmp_path, capsys):
    out = tmp_path / "out"
    rc, so, err = _cli(
        capsys,
        "sweep",
        TYPE2,
        *FAST,
        "--grid",
        "observer.params.gamma=5,40",
        "--grid",
        "controller.kp.0=2,8",
        "--out",
        out,
    )
    assert (rc, err) == (0, ""), err
    assert "4 runs (4 completed, 0 diverged, 0 failed)" in so
    rows = _rows(out)
    assert [(r["observer.params.gamma"], r["controller.kp.0"]) for r in rows] == [
        (5.0, 2.0),
        (5.0, 8.0),
        (40.0, 2.0),
        (40.0, 8.0),
    ]
    for r in rows:

        def edit(d, r=r):
            d["duration"] = 0.05
            d["observer"]["params"]["gamma"] = [r["observer.params.gamma"]] * 2
            d["controller"]["kp"][0] = r["controller.kp.0"]

        _assert_ran(r, _edited(TYPE2, edit))
    # the plug-in's own parameter changes its estimate (the column is not just a label)
    assert rows[0]["rms_de_v"] != rows[2]["rms_de_v"]
    # and its sweep.toml runs it again: the plug-in is found through the recorded plugin_path
    rc, _, err = _cli(
        capsys, "sweep", out / "sweep.toml", "--workers", "1", "--out", tmp_path / "b"
    )
    assert (rc, err) == (0, "")
    assert pq.read_table(tmp_path / "b" / "results.parquet").equals(
        pq.read_table(out / "results.parquet")
    )


def test_a_tracking_law_plugin_scenario_sweeps_its_params(tmp_path, capsys):
    out = tmp_path / "out"
    rc, _, err = _cli(
        capsys, "sweep", LOOKAHEAD, *FAST, "--grid", "controller.params.b=0.5,2", "--out", out
    )
    assert (rc, err) == (0, "")
    rows = _rows(out)
    assert [r["controller.params.b"] for r in rows] == [0.5, 2.0]
    for r in rows:

        def edit(d, r=r):
            d["duration"] = 0.05
            d["controller"]["params"]["b"] = r["controller.params.b"]

        _assert_ran(r, _edited(LOOKAHEAD, edit))
    assert rows[0]["rms_de_v"] != rows[1]["rms_de_v"]


PLUGIN_CONTROLLER = '''
from wmr.api import Controller


class PCtl(Controller):
    """tau_r = tau_l = -gain (v - v_d) [N m]: a proportional loop on the forward speed."""

    def __init__(self, gain):
        self.gain = gain

    def reset(self, m):
        pass

    def compute(self, m):
        t = -self.gain * (m.v - m.v_ref)
        return t, t
'''


def test_a_controller_plugin_scenario_sweeps_its_params_and_refuses_the_papers_keys(
    tmp_path, capsys
):
    (tmp_path / "hostile_sweep_pctl.py").write_text(PLUGIN_CONTROLLER)
    path = tmp_path / "pctl.toml"
    path.write_text(
        'name = "pctl"\nmode = "velocity"\nduration = 1.0\n[reference]\nv = 1.0\nomega = 0.0\n'
        '[controller]\nkind = "hostile_sweep_pctl:PCtl"\n[controller.params]\ngain = 1.0\n'
        '[[disturbance]]\nkind = "sinusoid"\nchannel = "v"\namplitude = 0.5\nfrequency_hz = 2.0\n'
    )
    out = tmp_path / "out"
    rc, _, err = _cli(
        capsys, "sweep", path, *FAST, "--grid", "controller.params.gain=0.5,4", "--out", out
    )
    assert (rc, err) == (0, ""), err
    rows = _rows(out)
    assert [(r["controller.params.gain"], r["status"]) for r in rows] == [
        (0.5, "completed"),
        (4.0, "completed"),
    ]
    for r in rows:

        def edit(d, r=r):
            d["duration"] = 0.05
            d["controller"]["params"]["gain"] = r["controller.params.gain"]

        _assert_ran(r, _edited(path, edit))
    assert rows[0]["rms_de_v"] != rows[1]["rms_de_v"]
    # the paper controller's fields are not keys of a plug-in controller (the scenario file
    # refuses them): the usual one-line error, nothing written
    before = _tree(tmp_path)
    rc, _, err = _cli(
        capsys, "sweep", path, *FAST, "--grid", "controller.anti_windup=none", "--out", out / "x"
    )
    assert rc == EXIT_BAD_INPUT
    assert err == (
        "wmr: error: grid.controller.anti_windup: not a field of this scenario; did you "
        f"mean controller.kind or controller.params.gain?{HINT}\n"
    )
    assert _tree(tmp_path) == before


@pytest.mark.parametrize(
    ("scenario", "key", "hint"),
    [
        (
            TYPE2,
            "observer.gamma",
            "did you mean observer.params.gamma or observer.params.gamma.1 or "
            "observer.params.gamma.0?",
        ),
        (TYPE2, "observer.eso_bandwidth", "did you mean observer.kind?"),
        (
            TYPE2,
            "observer.params.gama",
            "did you mean observer.params.gamma or "
            "observer.params.gamma.1 or observer.params.gamma.0?",
        ),
        (
            LOOKAHEAD,
            "controller.params.c",
            "did you mean controller.params.k or controller.params.b or controller.kp.1?",
        ),
    ],
    ids=["observer.gamma", "observer.eso_bandwidth", "params-typo", "law-params-unknown"],
)
def test_a_key_a_plugin_scenario_lacks_is_one_line_and_nothing_written(
    tmp_path, capsys, scenario, key, hint
):
    rc, so, err = _cli(
        capsys, "sweep", scenario, *FAST, "--grid", f"{key}=1,2", "--out", tmp_path / "out"
    )
    assert (rc, so) == (EXIT_BAD_INPUT, "")
    assert err == f"wmr: error: grid.{key}: not a field of this scenario; {hint}{HINT}\n"
    assert list(tmp_path.iterdir()) == []


def test_full_dict_holds_exactly_what_the_scenario_file_takes():
    """The sweep's dict of a scenario reads back to that scenario, and holds the fields of
    the tables that to_dict leaves out only where the scenario takes them."""
    for sc in [presets.get(n) for n in ("paper-velocity", "tuned-circle")] + [
        S.load(TYPE2),
        S.load(LOOKAHEAD),
    ]:
        assert K.to_scenario(K.full_dict(sc)) == sc, sc.name
    plug = K.full_dict(S.load(TYPE2))["observer"]
    assert plug == {"kind": "type2_dob:Type2DOB", "params": {"gamma": [20.0, 20.0]}}
    builtin = K.full_dict(presets.get("paper-velocity"))
    assert set(builtin["observer"]) == {"kind", "gamma", "mu", "nu", "eso_bandwidth"}
    # velocity mode has no tracking law: controller.rho is not a key there
    assert set(builtin["controller"]) == {"kp", "kd", "kind", "anti_windup", "allocation"}
    # a "not set" field (None) is a key of a table that takes its other fields
    assert builtin["mujoco"] == {"velocity_source": "body", "timestep": None}


# --- 6: inf where the field takes it -----------------------------------------------------------


def test_grid_inf_runs_unlimited_and_the_table_the_csv_and_sweep_toml_hold_it(tmp_path, capsys):
    # tuned-velocity's 1 Hz, 2 N disturbance needs ~0.05 N m per wheel: 0.001 N m saturates
    out = tmp_path / "out"
    rc, _, err = _cli(
        capsys,
        "sweep",
        "tuned-velocity",
        *FAST,
        "--grid",
        "actuator.torque_limit=0.001,inf",
        "--out",
        out,
    )
    assert (rc, err) == (0, "")
    t = pq.read_table(out / "results.parquet")
    assert t.schema.field("actuator.torque_limit").type == pa.float64()
    assert t.column("actuator.torque_limit").to_pylist() == [0.001, math.inf]
    base = presets.get("tuned-velocity").with_duration(0.05)
    for r in t.to_pylist():
        limit = r["actuator.torque_limit"]
        _assert_ran(r, replace(base, actuator=ActuatorSpec(torque_limit=limit)))
    assert t.column("rms_de_v")[0] != t.column("rms_de_v")[1]  # the limit acts
    csv = pcsv.read_csv(out / "results.csv")
    assert csv.column("actuator.torque_limit").to_pylist() == [0.001, math.inf]
    text = (out / "sweep.toml").read_text()
    assert 'key = "actuator.torque_limit"\nvalues = [0.001, inf]\n' in text
    rc, _, err = _cli(
        capsys, "sweep", out / "sweep.toml", "--workers", "1", "--out", tmp_path / "b"
    )
    assert (rc, err) == (0, "")
    assert pq.read_table(tmp_path / "b" / "results.parquet").equals(t)
    # the summary figure draws the unlimited run, as a category (a line cannot reach inf)
    from wmr.sweep import spec as Sp
    from wmr.sweep.figures import summary_figures

    spec = Sp.loads(tomllib.loads(text))
    (fig,) = summary_figures(spec, t).values()
    ticks = [x.get_text() for x in fig.axes[-1].get_xticklabels()]
    assert ticks == ["0.001", "inf"]


def test_sample_choice_draws_inf_and_a_real_field_written_as_an_integer_takes_reals(
    tmp_path, capsys
):
    out = tmp_path / "out"
    rc, _, err = _cli(
        capsys,
        "sweep",
        "tuned-velocity",
        *FAST,
        "--sample",
        "actuator.torque_limit=choice(0.001, inf)",
        "--samples",
        "6",
        "--out",
        out,
    )
    assert (rc, err) == (0, "")
    limits = [r["actuator.torque_limit"] for r in _rows(out)]
    # 6 draws of two values: both appear unless all 6 agree (probability 2 x 2^-6 for any
    # seed; for seed 0 they do not, which this pins)
    assert set(limits) == {0.001, math.inf}
    # duration = 1 is a real field all the same (the scenario takes 1.0): 0.05 is a value
    path = tmp_path / "int.toml"
    path.write_text(
        S.dumps(presets.get("tuned-velocity")).replace("duration = 20.0", "duration = 1")
    )
    assert "duration = 1\n" in path.read_text()
    rc, _, err = _cli(
        capsys,
        "sweep",
        path,
        "--workers",
        "1",
        "--no-figures",
        "--grid",
        "duration=0.05,0.1",
        "--out",
        tmp_path / "d",
    )
    assert (rc, err) == (0, "")
    assert [r["duration"] for r in _rows(tmp_path / "d")] == [0.05, 0.1]


REFUSED = [
    (
        ["--grid", "actuator.torque_limit=1.5,-inf"],
        "grid.actuator.torque_limit: the value -inf the scenario refuses: "
        "actuator.torque_limit: must be > 0 (inf: unlimited), got -inf",
    ),
    (
        ["--grid", "controller.kp=1,inf"],
        "grid.controller.kp: the value inf the scenario refuses: controller.kp[0]: must be "
        "finite, got inf",
    ),
    (
        ["--grid", "controller.kp=[1, inf]"],
        "grid.controller.kp: the value [1, inf] the scenario refuses: controller.kp[1]: must "
        "be finite, got inf",
    ),
    (
        ["--grid", "robot.wheel_friction=inf"],
        "grid.robot.wheel_friction: the value inf the scenario refuses: robot.wheel_friction: "
        "must be finite, got inf",
    ),
    (
        ["--sample", "controller.kd=choice(1, -inf)", "--samples", "2"],
        "sample.controller.kd: choice(1, -inf) reaches -inf, which the scenario refuses: "
        "controller.kd[0]: must be finite, got -inf",
    ),
    (["--grid", "noise.seed=inf"], "grid.noise.seed: expects an integer, got inf"),
    (["--grid", "noise.seed=1.5"], "grid.noise.seed: expects an integer, got 1.5"),
    (
        ["--grid", "actuator.torque_limit=1.5,nan"],
        "grid.actuator.torque_limit: nan is not a value (no scenario field takes it)",
    ),
    (
        ["--grid", "controller.kp=[1, nan]"],
        "grid.controller.kp: nan is not a value (no scenario field takes it)",
    ),
    (
        ["--sample", "actuator.torque_limit=choice(1.5, nan)", "--samples", "2"],
        "sample.actuator.torque_limit: nan is not a value (no scenario field takes it)",
    ),
    # an interval to infinity has no uniform draw, nor a grid generator any spacing
    (
        ["--sample", "actuator.torque_limit=uniform(1, inf)", "--samples", "2"],
        "sample.actuator.torque_limit: uniform(a, b) takes finite numbers, got inf",
    ),
    (
        ["--grid", "actuator.torque_limit=geomspace(1, inf, 3)"],
        "grid.actuator.torque_limit: geomspace(a, b, n) takes finite numbers, got inf",
    ),
]


@pytest.mark.parametrize(("args", "line"), REFUSED, ids=[" ".join(a) for a, _ in REFUSED])
def test_inf_where_the_field_refuses_it_and_nan_anywhere_are_one_line(tmp_path, capsys, args, line):
    rc, so, err = _cli(capsys, "sweep", "paper-velocity", *FAST, *args, "--out", tmp_path / "o")
    assert (rc, so, err) == (EXIT_BAD_INPUT, "", f"wmr: error: {line}\n")
    assert list(tmp_path.iterdir()) == []


def test_a_sweep_toml_with_inf_values_runs_and_one_with_nan_is_refused(tmp_path, capsys):
    from wmr.sweep import spec as Sp

    spec = Sp.build(
        presets.get("paper-velocity").with_duration(0.05), ["actuator.torque_limit=1.5,inf"]
    )
    text = Sp.dumps(spec)
    assert "values = [1.5, inf]" in text
    (tmp_path / "ok.toml").write_text(text)
    rc, _, err = _cli(
        capsys, "sweep", tmp_path / "ok.toml", "--workers", "1", "--out", tmp_path / "o"
    )
    assert (rc, err) == (0, "")
    assert [r["actuator.torque_limit"] for r in _rows(tmp_path / "o")] == [1.5, math.inf]
    (tmp_path / "nan.toml").write_text(text.replace("values = [1.5, inf]", "values = [1.5, nan]"))
    before = _tree(tmp_path)
    rc, _, err = _cli(
        capsys, "sweep", tmp_path / "nan.toml", "--workers", "1", "--out", tmp_path / "n"
    )
    assert rc == EXIT_BAD_INPUT
    assert (
        err == "wmr: error: grid.actuator.torque_limit: nan is not a value (no scenario "
        "field takes it)\n"
    )
    assert _tree(tmp_path) == before


# --- 9: a damaged resume state --------------------------------------------------------------


def _interrupting_write(monkeypatch, after: int) -> None:
    """State.write keeps ``after`` parts, then the sweep is interrupted (as by Ctrl-C)."""
    write = R.State.write
    kept = []

    def write_then_stop(self, outcome, runs):
        write(self, outcome, runs)
        kept.append(outcome.batch)
        if len(kept) == after:
            raise KeyboardInterrupt

    monkeypatch.setattr(R.State, "write", write_then_stop)


# 4 runs in 4 batches, every trace kept: batch i is run i, its trace traces/run-00000i.npz
RESUME = [
    "sweep",
    "paper-velocity",
    *FAST,
    "--grid",
    "actuator.torque_limit=1.5,inf",
    "--grid",
    "controller.kp=1,2",
    "--batch-size",
    "1",
    "--keep-traces",
    "all",
    "--out",
    "out",
]


def _interrupted(monkeypatch, capsys, cwd: Path, argv=RESUME) -> Path:
    """``argv``'s sweep into ``cwd/out`` stopped after two of its four batches."""
    monkeypatch.chdir(cwd)
    with monkeypatch.context() as m:
        _interrupting_write(m, 2)
        rc, _, err = _cli(capsys, *argv)
    assert rc == EXIT_INTERRUPTED, err
    state = cwd / ".out.sweep"
    assert sorted(p.name for p in (state / "parts").iterdir()) == [
        "batch-000000.parquet",
        "batch-000001.parquet",
    ]
    return state


def test_resume_with_inf_values_finishes_the_sweep_it_was_interrupted_in(
    tmp_path, monkeypatch, capsys
):
    state = _interrupted(monkeypatch, capsys, tmp_path)
    recorded = (state / "sweep.toml").read_text()
    assert "values = [1.5, inf]" in recorded
    rc, so, err = _cli(capsys, *RESUME, "--resume")
    assert (rc, err) == (0, "")
    assert "2 done before (--resume)" in so
    assert not state.exists()
    resumed = pq.read_table(tmp_path / "out" / "results.parquet")
    assert resumed.column("actuator.torque_limit").to_pylist() == [1.5, 1.5, math.inf, math.inf]
    whole = RESUME[:-1] + ["whole"]
    assert _cli(capsys, *whole)[0] == 0
    assert resumed.equals(pq.read_table(tmp_path / "whole" / "results.parquet"))


def _truncate(state: Path) -> None:
    p = state / "parts" / "batch-000001.parquet"
    p.write_bytes(p.read_bytes()[:300])


def _other_sweeps_part(state: Path, tmp: Path, monkeypatch, capsys) -> None:
    """batch 1's part replaced by batch 1 of a sweep with other grid values."""
    other = tmp / "other"
    other.mkdir()
    argv = [a.replace("1.5,inf", "2.5,inf") for a in RESUME]
    other_state = _interrupted(monkeypatch, capsys, other, argv)
    monkeypatch.chdir(tmp)
    shutil.copy(other_state / "parts" / "batch-000001.parquet", state / "parts")
    shutil.rmtree(other)


class LibraryWorded(str):
    """A cause whose wording after ``<prefix>: `` is pyarrow's or tomllib's, which changes
    between their versions: only the prefix is ours to check (the rest is one line)."""


def _why(why: str) -> str:
    """The regex of a cause in the one-line message."""
    if isinstance(why, LibraryWorded):
        return re.escape(f"{why}: ") + r"[^\n]+"
    return re.escape(why)


DAMAGE = {
    "truncated": (
        _truncate,
        "parts/batch-000001.parquet",
        LibraryWorded("unreadable"),
    ),
    "empty": (
        lambda s: (s / "parts" / "batch-000001.parquet").write_bytes(b""),
        "parts/batch-000001.parquet",
        LibraryWorded("unreadable"),
    ),
    "not parquet": (
        lambda s: (s / "parts" / "batch-000000.parquet").write_text("run,status\n0,completed\n"),
        "parts/batch-000000.parquet",
        LibraryWorded("unreadable"),
    ),
    "a directory": (
        lambda s: (s / "parts" / "batch-000002.parquet").mkdir(),
        "parts/batch-000002.parquet",
        "not a file",
    ),
    "another sweep's part": (
        "other",
        "parts/batch-000001.parquet",
        "written by another sweep",
    ),
    "no rows": (
        lambda s: pq.write_table(
            pq.read_table(s / "parts" / "batch-000001.parquet").slice(0, 0),
            s / "parts" / "batch-000001.parquet",
        ),
        "parts/batch-000001.parquet",
        "holds no runs",
    ),
    "a run twice": (
        lambda s: shutil.copy(
            s / "parts" / "batch-000000.parquet", s / "parts" / "batch-000003.parquet"
        ),
        "parts/batch-000003.parquet",
        "run 0 is also in batch-000000.parquet",
    ),
    "a kept trace missing": (
        lambda s: (s / "traces" / "run-000001.npz").unlink(),
        "parts/batch-000001.parquet",
        "run 1's trace traces/run-000001.npz is not in the state",
    ),
    "manifest missing": (
        lambda s: (s / "sweep.toml").unlink(),
        "sweep.toml",
        "missing",
    ),
    "manifest not TOML": (
        lambda s: (s / "sweep.toml").write_text("[sweep\n"),
        "sweep.toml",
        LibraryWorded("not a sweep file"),
    ),
}


@pytest.mark.parametrize("kind", list(DAMAGE))
def test_a_damaged_resume_state_is_named_on_resume_and_on_a_plain_rerun(
    tmp_path, monkeypatch, capsys, kind
):
    state = _interrupted(monkeypatch, capsys, tmp_path)
    damage, name, why = DAMAGE[kind]
    if damage == "other":
        _other_sweeps_part(state, tmp_path, monkeypatch, capsys)
    else:
        damage(state)
    before = _tree(tmp_path)
    line = (
        re.escape(f"wmr: error: .out.sweep/{name}: damaged resume state (")
        + _why(why)
        + re.escape("); --force without --resume starts the sweep over")
        + "\n"
    )
    for extra in (["--resume"], [], ["--resume", "--force"]):
        rc, so, err = _cli(capsys, *RESUME, *extra)
        assert (rc, so) == (EXIT_BAD_INPUT, ""), extra
        assert re.fullmatch(line, err), (extra, err)
        assert _tree(tmp_path) == before, extra  # nothing written, nothing removed
    # --force starts over: the whole sweep, the damaged state gone
    rc, _, err = _cli(capsys, *RESUME, "--force")
    assert (rc, err) == (0, "")
    assert not state.exists()
    assert [r["status"] for r in _rows(tmp_path / "out")] == ["completed"] * 4


def test_a_part_under_another_batchs_name_is_named_when_resumed(tmp_path, monkeypatch, capsys):
    """batch 1's part renamed to batch 2 (whose runs it does not hold): a plain rerun counts
    two runs done (each part is sound in itself); --resume, which knows the batches, names
    it."""
    state = _interrupted(monkeypatch, capsys, tmp_path)
    parts = state / "parts"
    (parts / "batch-000001.parquet").rename(parts / "batch-000002.parquet")
    before = _tree(tmp_path)
    rc, _, err = _cli(capsys, *RESUME)
    assert rc == EXIT_BAD_INPUT
    assert err == (
        "wmr: error: out: an interrupted sweep into out left .out.sweep (2 runs done); pass "
        "--resume to finish it, or --force to start over\n"
    )
    rc, so, err = _cli(capsys, *RESUME, "--resume")
    assert (rc, so) == (EXIT_BAD_INPUT, "")
    assert err == (
        "wmr: error: .out.sweep/parts/batch-000002.parquet: damaged resume state (holds runs "
        "[1], not batch 2's); --force without --resume starts the sweep over\n"
    )
    assert _tree(tmp_path) == before
    (parts / "batch-000002.parquet").rename(parts / "batch-000009.parquet")
    before = _tree(tmp_path)
    rc, _, err = _cli(capsys, *RESUME, "--resume")
    assert err == (
        "wmr: error: .out.sweep/parts/batch-000009.parquet: damaged resume state (this sweep "
        "has no batch 9); --force without --resume starts the sweep over\n"
    )
    assert rc == EXIT_BAD_INPUT and _tree(tmp_path) == before


def test_a_part_of_an_older_wmr_without_a_fingerprint_is_resumed(tmp_path, monkeypatch, capsys):
    """Parts written before the fingerprint have no ``wmr_sweep`` metadata: their state's
    sweep.toml, which --resume matches, is what they are resumed by."""
    state = _interrupted(monkeypatch, capsys, tmp_path)
    for p in (state / "parts").iterdir():
        t = pq.read_table(p)
        assert (
            t.schema.metadata[R.PART_KEY]
            == R.fingerprint((state / "sweep.toml").read_text()).encode()
        )
        pq.write_table(t.replace_schema_metadata(None), p)
    rc, so, err = _cli(capsys, *RESUME, "--resume")
    assert (rc, err) == (0, "")
    assert "2 done before (--resume)" in so
