"""wmr evaluate: the suite is fixed and versioned, the scores are their closed forms, a user's
plug-in is scored beside the built-ins, reruns are bit-identical, bad input is one line, and
the leaderboard in docs/evaluate.md is the committed generated one.

The command runs here with --quick (every duration x 0.1) on one or two tasks: the checks are
of which rows a run writes and of reproducibility, which do not need long runs.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from wmr.cli import main
from wmr.evaluate import contestants as C
from wmr.evaluate import figures as F
from wmr.evaluate import leaderboard as L
from wmr.evaluate import score as Sc
from wmr.evaluate import suite as S
from wmr.trace import Trace

ROOT = Path(__file__).resolve().parents[1]


def _backend_works() -> bool:
    from wmr.render.backend import BackendError, check_backend

    try:
        check_backend()
        return True
    except BackendError:
        return False


def _read_video(path: Path) -> tuple[dict, int]:
    """The MP4's metadata and its number of frames."""
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    return meta, sum(1 for _ in gen)


# --- the suite ------------------------------------------------------------------------------


def test_suite_digest_is_the_recorded_one_of_its_version():
    # a change to any task (a duration, a disturbance, a plant) changes the digest: bump
    # SUITE_VERSION and record the new digest in DIGESTS
    assert S.digest() == S.DIGESTS[S.SUITE_VERSION]
    assert S.digest() == S.digest()  # built anew each call, the same scenarios


def test_the_digest_sees_a_change_of_one_task():
    from dataclasses import replace

    changed = list(S.SUITE)
    changed[0] = replace(changed[0], plants=("ideal",))
    assert S.digest(changed) != S.digest()


def test_every_reference_runs_on_both_plants_and_the_physical_conditions_on_mujoco():
    names = [t.name for t in S.SUITE]
    assert len(set(names)) == len(names)
    for ref in S.REFERENCES:
        assert next(t for t in S.SUITE if t.name == ref).plants == ("ideal", "mujoco")
    by = {t.name: t.scenario() for t in S.SUITE}
    assert by["slope"].arena.incline == S.SLOPE
    assert by["slippery"].arena.low_friction_patch == S.PATCH
    assert by["slippery"].actuator.kind == "dc"
    assert {t.name for t in S.SUITE if t.plants == ("mujoco",)} == {"slope", "slippery"}
    assert by["payload-drop"].events[0].mass == -S.PAYLOAD_MASS
    assert by["delay"].sensors.delay_steps(by["delay"].control_dt) == 20
    assert by["noise"].noise.active
    # every task keeps the paper's disturbance (its two sinusoids first)
    from wmr.scenario.presets import PAPER_DISTURBANCE

    assert all(sc.disturbances[:2] == PAPER_DISTURBANCE for sc in by.values())


def test_the_mismatch_is_relative_to_the_robots_true_inertia():
    from wmr.plants import nominal_robot

    assert nominal_robot().inertia == S.TRUE_INERTIA
    sc = next(t for t in S.SUITE if t.name == "mismatch").scenario()
    assert (sc.nominal.m_v, sc.nominal.m_w) == tuple(S.MISMATCH_RATIO * m for m in S.TRUE_INERTIA)


@pytest.mark.parametrize("task", S.SUITE, ids=lambda t: t.name)
def test_every_path_fits_in_the_arena(task):
    # 1 m of margin: the start is 0.36 m off the reference (E_p(0)), the robot's half-length
    # is ~0.2 m, and a tracking controller stays well within that of its reference
    sc = task.scenario()
    pts = np.array(sc.reference.path(sc.duration, n=2000))
    lx, ly = sc.arena.floor_size
    assert np.max(np.abs(pts[:, 0])) < lx - 1.0
    assert np.max(np.abs(pts[:, 1])) < ly - 1.0
    if task.name == "slope":  # the sine never leaves the ramp's top before it ends
        assert pts[-1, 0] < S.SLOPE.end_x - 0.5
        assert np.max(np.abs(pts[:, 1])) < S.SLOPE.width / 2 - 0.5


def test_select_by_pattern_keeps_the_suite_order():
    assert [t.name for t in S.select("standard", "s*,circle")] == [
        "circle",
        "sine",
        "spline",
        "step",
        "slope",
        "slippery",
    ]


# --- scores against closed forms ----------------------------------------------------------


def _synthetic(n: int = 1000, dt: float = 0.01) -> Trace:
    k = np.arange(n, dtype=float)
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    half = np.arange(n) >= n // 2
    sig = {
        "t": k * dt,
        "x": np.zeros(n),
        "y": np.zeros(n),
        # p_k = hypot(0.6 k, 0.8 k) = k exactly in binary? not for every k: the closed form
        # below holds to rounding (relative 1e-15 per sample)
        "x_e": 0.6 * k,
        "y_e": 0.8 * k,
        "theta_e": 0.5 * sign,
        "tau_r": np.where(half, 3.0, 1.0),  # commanded: past the 1 N m applied in half the run
        "tau_l": np.full(n, -2.0),
        "tau_r_applied": np.ones(n),
        "tau_l_applied": np.full(n, -2.0),
    }
    return Trace(sig, {})


def test_scores_of_a_synthetic_trace_are_their_closed_forms():
    n, dt = 1000, 0.01
    s = Sc.scores(_synthetic(n, dt), dt)
    # p_k = k: sum k^2 = (n-1) n (2n-1) / 6. Relative 1e-13: hypot and the mean's sum over
    # 1000 samples round at ~1e-16 each (measured: 2e-16)
    assert s["rms_pos_error"] == pytest.approx(math.sqrt((n - 1) * (2 * n - 1) / 6), rel=1e-13)
    assert s["max_pos_error"] == pytest.approx(n - 1, rel=1e-15)
    assert s["final_pos_error"] == pytest.approx(n - 1, rel=1e-15)
    assert s["rms_heading_error"] == 0.5  # |theta_e| = 0.5 on every sample: exact
    assert s["max_heading_error"] == 0.5
    # (1^2 + 2^2) on each of n samples held for dt; (|1| + |-2|) / 2
    assert s["effort"] == pytest.approx(5.0 * n * dt, rel=1e-14)  # one sum of 1000 fives
    assert s["mean_abs_tau"] == 1.5
    assert s["at_limit_fraction"] == 0.5  # commanded 3 against 1 applied on the second half


def test_a_run_that_leaves_the_arena_fails_with_the_time_it_left():
    from wmr.evaluate.suite import base

    sc = base("circle")
    tr = _synthetic(1000, 0.01)
    tr.signals["x"] = np.where(np.arange(1000) >= 700, 10.5, 0.0)  # the floor's half size: 10 m
    r = Sc.row("completed", None, tr, sc)
    assert r["status"] == "left-arena"
    assert r["failure"] == "left the arena at t = 7 s"
    assert r["failed_at"] == 7.0
    ok = Sc.row("completed", None, _synthetic(), sc)
    assert (ok["status"], ok["failure"], math.isnan(ok["failed_at"])) == ("completed", "", True)


def test_a_failed_run_without_a_trace_names_its_cause():
    r = Sc.row("failed", "controller: 'x:Y' raised", None, S.base("circle"))
    assert r["failure"] == "controller: 'x:Y' raised"
    assert all(math.isnan(r[k]) for k in Sc.SCORES)  # no trace: nothing scored, and it says so


def test_ranks_share_ties_and_put_failures_last():
    def r(c, rms, status="completed"):
        return {
            **{k: 0.0 for k in Sc.SCORES},
            "task": "t",
            "plant": "ideal",
            "controller": c,
            "rms_pos_error": rms,
            "status": status,
            "failure": "",
            "failed_at": math.nan,
        }

    rows = L.rank([r("a", 0.2), r("b", 0.1), r("c", 0.2), r("d", 0.01, "diverged")])
    assert [x["rank"] for x in rows] == [2, 1, 2, 4]
    ov = {o["controller"]: o for o in L.overview(rows)}
    assert ov["d"]["failures"] == 1 and math.isnan(ov["d"]["mean_rms_pos_error"])
    assert [o["controller"] for o in L.overview(rows)] == ["b", "a", "c", "d"]
    assert F.best_and_worst(rows)["best"]["controller"] == "b"


# --- the command ----------------------------------------------------------------------------

PLUGIN = '''
from wmr.api import Controller


class Zero(Controller):
    """No torque at all: the robot coasts on its initial speeds."""

    def compute(self, m):
        return 0.0, 0.0
'''


def _table(path: Path) -> list[dict]:
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_a_user_plugin_is_scored_beside_the_builtins(tmp_path, capsys, monkeypatch):
    (tmp_path / "zeroctl.py").write_text(PLUGIN)
    monkeypatch.chdir(tmp_path)  # module:Class is imported from the current directory
    # module:Class, and file.py:Class (relative: also a well-formed module path, the file wins)
    args = ["paper-dob", "lqr", "zeroctl:Zero", "zeroctl.py:Zero"]
    args += [str(ROOT / "examples" / "lookahead_law.toml")]
    code = main(
        ["evaluate", *args, "--tasks", "circle", "--plants", "ideal", "--quick"]
        + ["--workers", "1", "--out", str(tmp_path / "ev"), "--no-figures"]
    )
    assert code == 0, capsys.readouterr().err
    rows = _table(tmp_path / "ev" / "leaderboard.csv")
    names = [r["controller"] for r in rows]
    assert names == ["paper-dob", "lqr", "zeroctl:Zero", "zeroctl.py:Zero", "lookahead-circle"]
    assert all(r["status"] == "completed" for r in rows)
    # the two spellings of the one plug-in ran the same controller: the same scores
    assert rows[2]["rms_pos_error"] == rows[3]["rms_pos_error"]
    # it applied no torque at all (exactly: effort and torques are sums of zeros), the others
    # did
    assert float(rows[2]["effort"]) == 0.0 == float(rows[2]["mean_abs_tau"])
    assert all(float(r["effort"]) > 0.0 for r in rows if r is not rows[2] and r is not rows[3])


def test_reruns_are_bit_identical_in_process_and_on_worker_processes(tmp_path, capsys):
    import pyarrow.parquet as pq

    common = ["evaluate", "paper-dob", "smc", "--tasks", "circle,slope", "--quick"]
    for i, workers in enumerate(("1", "2")):
        code = main(common + ["--workers", workers, "--out", str(tmp_path / f"e{i}")])
        assert code == 0, capsys.readouterr().err
    a, b = tmp_path / "e0", tmp_path / "e1"
    for name in ("leaderboard.csv", "leaderboard.md", "leaderboard.json", "overview.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert pq.read_table(a / "leaderboard.parquet").equals(pq.read_table(b / "leaderboard.parquet"))
    rows = _table(a / "leaderboard.csv")
    assert [(r["task"], r["plant"]) for r in rows] == [
        ("circle", "ideal"),
        ("circle", "ideal"),
        ("circle", "mujoco"),
        ("circle", "mujoco"),
        ("slope", "mujoco"),
        ("slope", "mujoco"),
    ]
    figs = sorted(p.name for p in (a / "figures").iterdir())
    assert figs == [
        "overview.png",
        "path-best.png",
        "path-worst.png",
        "task-circle.png",
        "task-slope.png",
    ]


@pytest.mark.skipif(
    importlib.util.find_spec("distributed") is None and not os.environ.get("WMR_REQUIRE_DASK"),
    reason="dask.distributed not installed (pip install -e '.[cluster]')",
)
def test_a_dask_cluster_gives_the_same_table_as_this_process(tmp_path, capsys):
    common = ["evaluate", "paper-dob", "lqr", "--tasks", "circle", "--plants", "ideal"]
    common += ["--quick", "--no-figures"]
    assert main(common + ["--workers", "1", "--out", str(tmp_path / "a")]) == 0
    assert main(common + ["--dask", "--workers", "2", "--out", str(tmp_path / "b")]) == 0
    capsys.readouterr()
    for name in ("leaderboard.csv", "leaderboard.md", "leaderboard.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["nosuch"],
            "controller: 'nosuch' is not one of 'paper-dob', 'paper-no-dob', 'lqr', "
            "'smc', 'adrc', 'mpc', 'package.module:ClassName', 'file.py:ClassName' or a "
            "scenario .toml",
        ),
        (["lqr", "lqr"], "controller: 'lqr' given twice"),
        (
            ["--tasks", "nosuch"],
            "tasks: 'nosuch' matches no task; tasks: circle, lemniscate, "
            "sine, spline, step, payload-drop, noise, delay, mismatch, slope, slippery",
        ),
        (["--suite", "big"], "suite: 'big' is not one of 'standard'"),
        (
            ["--videos", "--plants", "ideal"],
            "videos: the films are of MuJoCo runs; add mujoco to --plants",
        ),
        (["--plants", "ideal,moon"], "plant: 'moon' is not one of 'ideal', 'mujoco'"),
        (
            ["--tasks", "slope", "--plants", "ideal"],
            "tasks: none of the selected tasks runs on ideal (slope and slippery are MuJoCo only)",
        ),
        (
            ["nosuchmod:Cls"],
            "controller.kind: 'nosuchmod:Cls': no module named 'nosuchmod' "
            "(searched '{cwd}' and sys.path)",
        ),
        (["--workers", "0"], None),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(
    tmp_path, capsys, monkeypatch, args, message
):
    monkeypatch.chdir(tmp_path)  # where a module:Class plug-in is looked for
    out = tmp_path / "ev"
    code = main(["evaluate", *args, "--quick", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1
    if message is not None:
        assert err == f"wmr: error: {message.format(cwd=tmp_path)}\n"
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.skipif(
    not _backend_works() and not os.environ.get("WMR_REQUIRE_GL"),
    reason="no OpenGL backend here (set WMR_REQUIRE_GL=1 to fail)",
)
def test_videos_film_the_best_and_worst_mujoco_runs(tmp_path, capsys):
    code = main(
        ["evaluate", "paper-dob", "smc", "--tasks", "step", "--quick", "--workers", "1"]
        + ["--no-figures", "--videos", "--out", str(tmp_path / "ev")]
    )
    assert code == 0, capsys.readouterr().err
    rows = [r for r in _table(tmp_path / "ev" / "leaderboard.csv") if r["plant"] == "mujoco"]
    best = min(rows, key=lambda r: float(r["rms_pos_error"]))
    worst = max(rows, key=lambda r: float(r["rms_pos_error"]))
    # under the step the DOB holds the path and the sliding mode is pushed off it (the
    # reference leaderboard's step rows): two different runs are filmed
    assert (best["controller"], worst["controller"]) == ("paper-dob", "smc")
    for which in ("best", "worst"):
        meta, frames = _read_video(tmp_path / "ev" / "videos" / f"{which}.mp4")
        # the whole (quick) run at the default 30 fps: ceil(T fps) frames (wmr.render.options)
        step = next(t for t in S.SUITE if t.name == "step")
        assert frames == math.ceil(step.scenario(S.QUICK_SCALE).duration * 30)
        assert meta["size"] == (640, 480)
    assert sorted(p.name for p in (tmp_path / "ev" / "videos").iterdir()) == [
        "best.mp4",
        "worst.mp4",
    ]


def test_results_are_never_overwritten_without_force(tmp_path, capsys):
    out = tmp_path / "ev"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    code = main(
        ["evaluate", "lqr", "--tasks", "circle", "--plants", "ideal", "--quick", "--out", str(out)]
    )
    assert code == 2
    assert "--force" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


# --- the published leaderboard --------------------------------------------------------------


def test_the_leaderboard_in_the_docs_is_the_generated_one():
    page = (ROOT / "docs" / "evaluate.md").read_text()
    for name in ("leaderboard", "tasks"):  # spliced by scripts/leaderboard_docs.py
        begin, end = f"<!-- {name}: begin -->\n", f"<!-- {name}: end -->"
        shown = page[page.index(begin) + len(begin) : page.index(end)]
        assert shown == (ROOT / "docs" / "leaderboard" / f"{name}.md").read_text(), name
    # the task list shown is today's suite's
    assert (ROOT / "docs" / "leaderboard" / "tasks.md").read_text() == S.markdown()
    record = json.loads((ROOT / "docs" / "leaderboard" / "leaderboard.json").read_text())
    assert record["suite_version"] == S.SUITE_VERSION and record["digest"] == S.digest()
    assert record["scale"] == 1.0 and record["controllers"] == {c: c for c in C.BUILTINS}
