"""The ``wmr`` command: outputs of run / reproduce / scenarios, and its strict error handling.

Bad input must give exit status 2, exactly one stderr line ``wmr: error: <message>`` naming the
field, no traceback, and nothing on disk. Numbers are compared exactly where the CLI only moves
them (JSON writes floats with repr, which round-trips float64 exactly; npz stores the arrays
verbatim), so any difference is a real bug, not rounding.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from wmr import cli, scenario
from wmr.analysis import metrics
from wmr.scenario import presets
from wmr.trace import TRAJECTORY_SIGNALS, Trace

REQUIRED_SIGNALS = (
    "t",
    "x",
    "y",
    "theta",
    "v",
    "omega",
    "v_ref",
    "omega_ref",
    "e_v",
    "de_v",
    "e_w",
    "de_w",
    "tau_r",
    "tau_l",
    "d_v",
    "d_w",
    "delta_v",
    "delta_w",
    "delta_hat_v",
    "delta_hat_w",
)
REQUIRED_METRICS = (
    "rms_de_v",
    "rms_de_w",
    "final_abs_de_v",
    "final_abs_de_w",
    "max_abs_tau_r",
    "max_abs_tau_l",
    "rms_dob_error_v",
    "rms_dob_error_w",
)
TRAJECTORY_METRICS = ("final_pos_error", "rms_pos_error", "final_abs_theta_e")


def _run(capsys, *argv) -> tuple[int, str, str]:
    rc = cli.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


# --- wmr run ------------------------------------------------------------------------------------


def test_run_velocity_writes_trace_metrics_scenario_and_figures(tmp_path, capsys):
    out = tmp_path / "tmp"
    rc, stdout, err = _run(capsys, "run", "paper-velocity", "--duration", "1", "--out", out)
    assert rc == 0, err
    assert "paper-velocity" in stdout

    trace = Trace.load(out / "trace.npz")
    assert set(REQUIRED_SIGNALS) <= set(trace.names)
    assert not set(TRAJECTORY_SIGNALS) & set(trace.names)
    assert len(trace) == 1001  # 1 s at the preset's 1 kHz, both ends recorded
    assert trace["t"][-1] == pytest.approx(1.0, abs=1e-12)

    record = json.loads((out / "metrics.json").read_text())
    assert record["scenario"] == "paper-velocity" and record["plant"] == "ideal"
    assert "wall" not in " ".join(record)  # no wall time: reruns compare equal
    recomputed = metrics.compute(trace)
    assert set(REQUIRED_METRICS) <= set(record)
    for key, value in recomputed.items():
        assert record[key] == value, key  # exact: JSON float repr round-trips float64

    expected = presets.PRESETS["paper-velocity"].with_duration(1.0)
    assert scenario.load(out / "scenario.toml") == expected

    for fig in ("velocities.png", "torques.png", "observer.png"):
        assert (out / fig).stat().st_size > 1000, fig
    assert not list(tmp_path.glob(".*")), "temporary directory left behind"


def test_run_trajectory_records_pose_errors_and_metrics(tmp_path, capsys):
    out = tmp_path / "circle"
    rc, _, err = _run(capsys, "run", "paper-circle", "--duration", "0.5", "--out", out)
    assert rc == 0, err
    trace = Trace.load(out / "trace.npz")
    assert set(REQUIRED_SIGNALS) | {"x_e", "y_e", "theta_e"} <= set(trace.names)
    record = json.loads((out / "metrics.json").read_text())
    assert set(REQUIRED_METRICS + TRAJECTORY_METRICS) <= set(record)
    for key, value in metrics.compute(trace).items():
        assert record[key] == value, key
    # E_p(0) = [2, 1, 0.5] of the paper: the recorded first error is the preset's.
    assert (trace["x_e"][0], trace["y_e"][0], trace["theta_e"][0]) == pytest.approx(
        (2.0, 1.0, 0.5), abs=1e-12
    )
    assert (out / "path.png").exists() and (out / "position_errors.png").exists()


def test_rerun_of_written_scenario_is_bit_identical(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert (
        _run(capsys, "run", "paper-circle", "--duration", "0.3", "--out", a, "--no-figures")[0] == 0
    )
    assert _run(capsys, "run", a / "scenario.toml", "--out", b, "--no-figures")[0] == 0
    ta, tb = Trace.load(a / "trace.npz"), Trace.load(b / "trace.npz")
    assert ta.equal(tb)
    assert ta.meta == tb.meta
    assert (a / "metrics.json").read_bytes() == (b / "metrics.json").read_bytes()
    assert (a / "scenario.toml").read_text() == (b / "scenario.toml").read_text()


def test_run_default_out_is_results_scenario_plant(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(capsys, "run", "tuned-ramp", "--duration", "0.2", "--no-figures")
    assert rc == 0, err
    assert (tmp_path / "results" / "tuned-ramp-ideal" / "trace.npz").exists()


# --- bad input ----------------------------------------------------------------------------------

_BASE_TOML = scenario.dumps(presets.PRESETS["paper-velocity"].with_duration(1.0))


def _edit(old: str, new: str) -> str:
    assert old in _BASE_TOML, old
    return _BASE_TOML.replace(old, new, 1)


# (id, TOML text or None, extra CLI args, text the error must contain)
BAD_INPUTS = [
    ("unknown-preset", None, ["run", "no-such-preset"], "no-such-preset"),
    ("missing-file", None, ["run", "missing.toml"], "cannot read"),
    ("invalid-toml", _BASE_TOML + "\n[[[oops\n", [], "not valid TOML"),
    ("unknown-top-key", "colour = 1\n" + _BASE_TOML, [], "colour"),
    ("unknown-nested-key", _edit("kp = ", "kpp = "), [], "controller.kpp"),
    ("unknown-disturbance-key", _edit("amplitude", "amplitud"), [], "disturbance[0].amplitud"),
    ("wrong-type-duration", _edit("duration = 1.0", 'duration = "ten"'), [], "duration"),
    ("wrong-type-gain", _edit("kp = [3.5, 3.5]", 'kp = "big"'), [], "controller.kp"),
    ("inf-duration", _edit("duration = 1.0", "duration = inf"), [], "duration"),
    ("nan-duration", _edit("duration = 1.0", "duration = nan"), [], "duration"),
    ("zero-duration", _edit("duration = 1.0", "duration = 0.0"), [], "duration"),
    ("negative-duration", _edit("duration = 1.0", "duration = -2.0"), [], "duration"),
    ("zero-control-dt", _edit("control_dt = 0.001", "control_dt = 0.0"), [], "control_dt"),
    ("negative-control-dt", _edit("control_dt = 0.001", "control_dt = -0.001"), [], "control_dt"),
    ("nan-control-dt", _edit("control_dt = 0.001", "control_dt = nan"), [], "control_dt"),
    ("cli-duration-text", None, ["run", "paper-velocity", "--duration", "ten"], "duration"),
    ("cli-duration-inf", None, ["run", "paper-velocity", "--duration", "inf"], "duration"),
    ("cli-duration-nan", None, ["run", "paper-velocity", "--duration", "nan"], "duration"),
    ("cli-duration-zero", None, ["run", "paper-velocity", "--duration", "0"], "duration"),
    ("cli-duration-negative", None, ["run", "paper-velocity", "--duration=-1"], "duration"),
    (
        "cli-duration-below-dt",
        None,
        ["run", "paper-velocity", "--duration", "0.0001"],
        "control_dt",
    ),
    ("unknown-plant", None, ["run", "paper-velocity", "--plant", "wooden"], "plant"),
    ("reproduce-unknown-plant", None, ["reproduce", "--plants", "ideal,wooden"], "plant"),
    ("reproduce-bad-scale", None, ["reproduce", "--duration-scale", "0"], "duration-scale"),
]


@pytest.mark.parametrize(
    "toml, args, field", [c[1:] for c in BAD_INPUTS], ids=[c[0] for c in BAD_INPUTS]
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(
    tmp_path, capsys, monkeypatch, toml, args, field
):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    if toml is not None:
        (tmp_path / "bad.toml").write_text(toml)
        args = ["run", "bad.toml"] + args
    rc, stdout, err = _run(capsys, *args, "--out", out)
    assert rc == 2
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("wmr: error: ")
    assert field in lines[0]
    assert "Traceback" not in err + stdout
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == (["bad.toml"] if toml else [])


@pytest.mark.parametrize("args", [["run", "no-such-preset"], ["run", "bad.toml"]])
def test_bad_input_in_a_subprocess_has_no_traceback(tmp_path, args):
    (tmp_path / "bad.toml").write_text(_edit("duration = 1.0", "duration = nan"))
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "wmr.cli", *args, "--out", str(out)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1, proc.stderr
    assert proc.stderr.startswith("wmr: error: ")
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_unallocatable_duration_is_a_one_line_error(tmp_path, capsys):
    out = tmp_path / "out"
    # 1e12 s at 1 kHz: a trace of 1e15 samples per signal cannot be allocated.
    rc, _, err = _run(capsys, "run", "paper-velocity", "--duration", "1e12", "--out", out)
    assert rc == 2
    assert len(err.splitlines()) == 1 and "duration" in err
    assert not out.exists()


@pytest.mark.parametrize(
    "argv, prog",
    [
        ([], "wmr"),
        (["run"], "wmr run"),
        (["run", "paper-velocity", "--bogus"], "wmr run"),
        (["nope"], "wmr"),
        (["render"], "wmr render"),
        (["study"], "wmr study"),
    ],
)
def test_usage_errors_are_one_line_exit_2(capsys, argv, prog):
    assert cli.main(argv) == 2
    cap = capsys.readouterr()
    lines = cap.err.splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith("wmr: error: ") and lines[0].endswith(f"(see '{prog} --help')")
    assert cap.out == ""


def test_help_exits_0(capsys):
    assert cli.main(["--help"]) == 0
    assert "reproduce" in capsys.readouterr().out


def test_mujoco_plant_runs_from_the_cli(tmp_path, capsys):
    """MuJoCo is a dependency (the ideal plant's parameters come from its compiled MJCF), so
    ``--plant mujoco`` must run: exit 0 and a trace with the contact plant's own signals."""
    out = tmp_path / "m"
    rc, stdout, err = _run(
        capsys,
        "run",
        "paper-velocity",
        "--plant",
        "mujoco",
        "--duration",
        "0.05",
        "--out",
        out,
        "--no-figures",
    )
    assert rc == 0, err
    assert "paper-velocity [mujoco]" in stdout
    assert json.loads((out / "metrics.json").read_text())["plant"] == "mujoco"
    trace = Trace.load(out / "trace.npz")
    assert {"wheel_speed_r", "wheel_speed_l", "slip_v", "v_enc", "v_body"} <= set(trace.names)
    assert len(trace) == 51 and trace.meta["mujoco_warnings"] == {}  # 0.05 s at 1 kHz


@pytest.mark.parametrize(
    "error", [ImportError("No module named 'mujoco'"), TypeError("half-built module")]
)
def test_reproduce_default_plants_skip_an_unimportable_mujoco(monkeypatch, error):
    real = importlib.import_module

    def fake(name, *a, **k):
        if name == "wmr.plants.mujoco":
            raise error
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", fake)
    plants, notes = cli._parse_plants(None)
    assert plants == ["ideal"]
    assert len(notes) == 1 and "skipped" in notes[0] and str(error) in notes[0]


# --- existing output, atomic writes -------------------------------------------------------------


def test_existing_output_needs_force(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("precious")
    rc, _, err = _run(capsys, "run", "paper-velocity", "--duration", "0.1", "--out", out)
    assert rc == 2
    assert len(err.splitlines()) == 1 and "--force" in err
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    assert (out / "keep.txt").read_text() == "precious"

    rc, _, err = _run(
        capsys,
        "run",
        "paper-velocity",
        "--duration",
        "0.1",
        "--out",
        out,
        "--force",
        "--no-figures",
    )
    assert rc == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "scenario.toml", "trace.npz"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no temporary directories left


def test_empty_existing_output_is_used_without_force(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    rc, _, err = _run(
        capsys, "run", "paper-velocity", "--duration", "0.1", "--out", out, "--no-figures"
    )
    assert rc == 0, err
    assert (out / "trace.npz").exists()


def test_output_that_is_a_file_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.write_text("x")
    rc, _, err = _run(capsys, "run", "paper-velocity", "--duration", "0.1", "--out", out, "--force")
    assert rc == 2 and "out" in err
    assert out.read_text() == "x"


@pytest.mark.parametrize("out", [".", "..", "./", "sub/..", "{cwd}"])
@pytest.mark.parametrize("contents", ["empty", "non-empty"])
@pytest.mark.parametrize("force", [False, True])
def test_out_may_not_be_the_working_directory_or_a_parent(
    tmp_path, capsys, monkeypatch, out, contents, force
):
    """``--out .`` (or a parent of the working directory) cannot be renamed into place: it is
    refused before the run, empty or not, with or without --force, and nothing is written
    (in particular no .partial-/.old- directories beside it)."""
    cwd = tmp_path / "work"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    if contents == "non-empty":
        (cwd / "mine.txt").write_text("x")
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    rc, stdout, err = _run(
        capsys,
        "run",
        "paper-velocity",
        "--duration",
        "0.1",
        "--no-figures",
        "--out",
        out.format(cwd=cwd),
        *(["--force"] if force else []),
    )
    assert rc == 2 and stdout == ""
    assert err.splitlines() == [err.strip()] and err.startswith("wmr: error: out: ")
    assert "must not be the current directory or one of its parents" in err
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before


def test_empty_out_is_an_error_not_the_default(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(capsys, "run", "paper-velocity", "--duration", "0.1", "--out", "")
    assert rc == 2 and err.startswith("wmr: error: out: must not be empty")
    assert list(tmp_path.iterdir()) == []  # in particular no results/paper-velocity-ideal


def test_relative_out_is_written_and_reported_where_it_is(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, stdout, err = _run(
        capsys, "run", "paper-velocity", "--duration", "0.1", "--no-figures", "--out", "./a/../b"
    )
    assert rc == 0, err
    assert (tmp_path / "b" / "trace.npz").is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["b"]  # "a" is never created
    assert "wrote b/: trace.npz" in stdout


@pytest.mark.parametrize(
    "out, why",
    [
        ("/proc/wmr-test/out", "cannot create"),  # /proc refuses new directories, even to root
        ("{file}/out", "is not a directory"),  # an ancestor that is a file
    ],
)
def test_out_that_cannot_be_created_is_refused_before_the_run(tmp_path, capsys, out, why):
    (tmp_path / "f").write_text("x")
    target = out.format(file=tmp_path / "f")
    rc, stdout, err = _run(capsys, "run", "paper-velocity", "--duration", "0.1", "--out", target)
    assert rc == 2 and stdout == ""  # before the run: no summary printed
    assert err.splitlines() == [err.strip()] and err.startswith("wmr: error: out: ")
    assert why in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]


def test_failure_to_create_out_at_write_time_is_one_line(tmp_path, capsys, monkeypatch):
    """The directory passed the checks, then cannot be made (a full disk, a race): one line,
    exit 2, nothing left."""
    import tempfile as _tempfile

    from wmr.outputs import report

    real = _tempfile.mkdtemp

    def mkdtemp(*a, prefix="", **k):
        if ".partial-" in prefix:
            raise OSError(28, "No space left on device")
        return real(*a, prefix=prefix, **k)

    monkeypatch.setattr(report.tempfile, "mkdtemp", mkdtemp)
    out = tmp_path / "deep" / "out"
    rc, _, err = _run(capsys, "run", "paper-velocity", "--duration", "0.1", "--out", out)
    assert rc == 2 and err.startswith("wmr: error: out: cannot create") and "No space" in err
    assert list(tmp_path.iterdir()) == []  # the parent it made is removed again


def test_failure_to_rename_into_place_keeps_the_old_output(tmp_path, capsys, monkeypatch):
    from wmr.outputs import report

    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    real = os.replace

    def replace(src, dst):  # the new output cannot be renamed into place
        if ".partial-" in str(src) and str(dst) == str(out):
            raise OSError(18, "Invalid cross-device link")
        return real(src, dst)

    monkeypatch.setattr(report.os, "replace", replace)
    rc, _, err = _run(
        capsys,
        "run",
        "paper-velocity",
        "--duration",
        "0.1",
        "--out",
        out,
        "--force",
        "--no-figures",
    )
    assert rc == 2 and err.startswith("wmr: error: out: cannot write") and err.count("\n") == 1
    assert [p.name for p in out.iterdir()] == ["old.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no .partial- / .old- left


def test_symlinked_out_is_refused_naming_the_link(tmp_path, capsys):
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    rc, _, err = _run(capsys, "run", "paper-velocity", "--duration", "0.1", "--out", link)
    assert rc == 2 and "is a symbolic link (give the real path)" in err
    assert list(real.iterdir()) == []


def test_force_refuses_to_replace_the_home_directory(tmp_path, capsys, monkeypatch):
    home = tmp_path / "home"
    (home / "me").mkdir(parents=True)
    (home / "me" / "notes.txt").write_text("x")
    monkeypatch.setenv("HOME", str(home / "me"))
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(
        capsys, "run", "paper-velocity", "--duration", "0.1", "--out", home, "--force"
    )
    assert rc == 2 and "refusing to replace" in err
    assert (home / "me" / "notes.txt").exists()


def test_crash_while_writing_leaves_nothing(tmp_path, capsys, monkeypatch):
    from wmr.outputs import report

    real = report.write_run

    def crash(directory, *a, **k):
        real(directory, *a, **k)  # some files written, then a failure
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(report, "write_run", crash)
    out = tmp_path / "deep" / "er" / "out"
    with pytest.raises(RuntimeError, match="disk on fire"):
        cli.main(["run", "paper-velocity", "--duration", "0.1", "--out", str(out), "--no-figures"])
    assert list(tmp_path.iterdir()) == []  # neither out, its temp dir, nor the parents made


def test_crash_with_force_keeps_the_old_output(tmp_path, capsys, monkeypatch):
    from wmr.outputs import report

    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    monkeypatch.setattr(report, "write_run", lambda *a, **k: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        cli.main(["run", "paper-velocity", "--duration", "0.1", "--out", str(out), "--force"])
    assert [p.name for p in out.iterdir()] == ["old.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


# --- scenarios, bench ---------------------------------------------------------------------------


def test_scenarios_lists_every_preset_with_its_description(capsys):
    rc, stdout, _ = _run(capsys, "scenarios")
    assert rc == 0
    lines = stdout.splitlines()
    named = presets.catalog()  # the presets, then the study scenarios
    assert len(lines) == len(named) > len(presets.PRESETS)
    for line, (name, sc) in zip(lines, named.items(), strict=False):
        assert line.startswith(name + " ") and sc.description in line


def test_scenarios_show_prints_loadable_toml(tmp_path, capsys):
    rc, stdout, _ = _run(capsys, "scenarios", "--show", "paper-circle")
    assert rc == 0
    (tmp_path / "s.toml").write_text(stdout)
    assert scenario.load(tmp_path / "s.toml") == presets.PRESETS["paper-circle"]
    rc, _, err = _run(capsys, "scenarios", "--show", "nope")
    assert rc == 2 and len(err.splitlines()) == 1


def test_bench_passes_its_arguments_to_the_package_benchmark(capsys, monkeypatch):
    """`wmr bench ARGS` is wmr.bench.command.main(ARGS): everything after `bench` is its own."""
    from wmr.bench import command

    seen = []
    monkeypatch.setattr(command, "main", lambda argv: seen.append(argv) or 3)
    rc, _, _ = _run(capsys, "bench", "--only", "ideal", "--help")
    assert rc == 3 and seen == [["--only", "ideal", "--help"]]


def test_bench_bad_section_is_a_one_line_error_naming_the_choices(capsys):
    rc, _, err = _run(capsys, "bench", "--only", "nope")
    assert rc == 2 and len(err.splitlines()) == 1
    assert err.startswith("wmr: error: only: 'nope' is not one of ideal, mujoco, render,")


@pytest.mark.parametrize(
    "args, start",
    [
        (["--only", "ideal,gpu"], "wmr: error: only: 'gpu' is not one of ideal, mujoco, render"),
        (["--repeat", "0"], "wmr: error: repeat: "),
        (["--repeat", "two"], "wmr: error: argument --repeat: "),
        (["--bogus"], "wmr: error: unrecognized arguments: --bogus"),
        (["--json", __file__], f"wmr: error: json: {__file__!r} exists"),  # never overwritten
    ],
)
def test_bench_bad_arguments_are_one_line_before_any_timing(capsys, args, start):
    rc, stdout, err = _run(capsys, "bench", *args)
    assert rc == 2 and stdout == ""  # nothing timed, nothing printed
    assert err.splitlines() == [err.strip()] and err.startswith(start), err


def test_bench_help_names_the_command(capsys):
    rc, stdout, _ = _run(capsys, "bench", "--help")
    assert rc == 0 and stdout.startswith("usage: wmr bench") and "--json" in stdout


# --- wmr reproduce ------------------------------------------------------------------------------


@pytest.mark.slow
def test_reproduce_writes_runs_paper_figures_and_report(tmp_path, capsys):
    from wmr.plots import PAPER_FIGURES

    out = tmp_path / "rep"
    # 1 % of the preset durations (0.1-0.6 s): every code path, a few seconds of plotting.
    rc, stdout, err = _run(
        capsys, "reproduce", "--plants", "ideal", "--duration-scale", "0.01", "--out", out
    )
    assert rc == 0, err
    names = list(presets.PAPER_PRESETS) + list(presets.TUNED_PRESETS)
    for name in names:
        run_dir = out / f"{name}-ideal"
        record = json.loads((run_dir / "metrics.json").read_text())
        assert record["scenario"] == name
        sc = scenario.load(run_dir / "scenario.toml")
        assert sc == presets.PRESETS[name].with_duration(presets.PRESETS[name].duration * 0.01)
        assert (run_dir / "observer.png").exists()
        if sc.mode == "trajectory":
            assert (run_dir / "path.png").exists()
    for stem in PAPER_FIGURES:
        assert (out / f"{stem}.png").stat().st_size > 1000, stem
    assert {"fig2_velocities", "fig3_torques", "fig8_torques"} <= set(PAPER_FIGURES)
    assert len([s for s in PAPER_FIGURES if s.startswith("fig")]) == 7  # Figs 2-8

    report = (out / "report.md").read_text()
    rows = [ln for ln in report.splitlines() if ln.startswith("| [")]
    assert len(rows) == len(names)
    header = next(ln for ln in report.splitlines() if ln.startswith("| run |"))
    for col in REQUIRED_METRICS + TRAJECTORY_METRICS:
        assert col in header
    # Every relative link in the report points at a file that exists.
    for target in re.findall(r"\]\(([^)]+)\)", report):
        assert (out / target).exists(), target
    assert "6 runs" in stdout
    # the notes (here: the scaled durations) are a bullet list of their own, not run-on text
    lines = report.splitlines()
    note = next(i for i, ln in enumerate(lines) if "--duration-scale" in ln)
    assert lines[note].startswith("- ") and lines[note - 1] == "" and lines[note + 1] == ""
    # The table's numbers are the runs' metrics (4 significant digits).
    circle = json.loads((out / "paper-circle-ideal" / "metrics.json").read_text())
    row = next(r for r in rows if r.startswith("| [paper-circle]"))
    assert f"{circle['final_pos_error']:.4g}" in row


def test_reproduce_refuses_existing_output_before_running(tmp_path, capsys):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "x").write_text("x")
    rc, stdout, err = _run(capsys, "reproduce", "--plants", "ideal", "--out", out)
    assert rc == 2 and "--force" in err and stdout == ""
    assert [p.name for p in out.iterdir()] == ["x"]


def test_plots_are_reusable_from_python():
    from matplotlib.figure import Figure

    from wmr import loop, plots

    tr = loop.run(presets.PRESETS["paper-circle"].with_duration(0.2), "ideal")
    for fig in plots.run_figures(tr).values():
        assert isinstance(fig, Figure)
    fig = plots.velocities([("a", tr), ("b", tr)])
    assert isinstance(fig, Figure)
    # min/max decimation keeps the extremes and the ends, and caps the point count.
    t = np.linspace(0.0, 60.0, 60_001)
    y = np.sin(2 * np.pi * 20 * t)
    td, yd = plots.decimate(t, y)
    assert len(td) <= plots.MAX_POINTS + 2
    assert yd.max() == y.max() and yd.min() == y.min()
    assert td[0] == t[0] and td[-1] == t[-1] and np.all(np.diff(td) > 0)


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "paper-velocity", "--duration", "0.1"],
        ["compare", "tuned-velocity", "--duration", "0.1"],
        ["study", "rejection", "--quick"],
        ["reproduce", "--plants", "ideal", "--duration-scale", "0.01"],
        ["render", "paper-circle", "--duration", "0.1"],
    ],
    ids=lambda a: a[0],
)
def test_unusable_gl_backend_is_one_line_for_every_command(tmp_path, argv):
    """Importing mujoco with an invalid MUJOCO_GL raises; every command turns that into one
    line naming MUJOCO_GL and the valid backends, exit 2, nothing written (the ideal plant
    needs MuJoCo too: its parameters come from the compiled MJCF)."""
    out = tmp_path / "o"
    proc = subprocess.run(
        [sys.executable, "-m", "wmr.cli", *argv, "--out", str(out)],
        env={**os.environ, "MUJOCO_GL": "bogus"},
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert (
        lines[0].startswith("wmr: error: MUJOCO_GL:") and "egl" in lines[0] and "osmesa" in lines[0]
    )
    assert proc.stdout == ""
    assert list(tmp_path.iterdir()) == []  # neither --out nor a default results/ directory
