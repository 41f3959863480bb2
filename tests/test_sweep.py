"""wmr sweep: grids and Monte Carlo draws applied through the TOML dict, batches on local
processes and on a Dask LocalCluster, the results table, --resume after SIGKILL, bad input.

Every sweep here runs the ideal plant for 0.3 s (300 control steps): the checks are of which
scenario each row ran and of reproducibility, which do not need long runs.
"""

from __future__ import annotations

import importlib.util
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
import pyarrow.csv as pcsv  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

from wmr import loop  # noqa: E402
from wmr import scenario as S  # noqa: E402
from wmr.analysis import metrics  # noqa: E402
from wmr.cli import main  # noqa: E402
from wmr.scenario import presets  # noqa: E402
from wmr.scenario.params import Gains  # noqa: E402
from wmr.sweep import distributions as D  # noqa: E402
from wmr.sweep import runner  # noqa: E402
from wmr.sweep import spec as Sp  # noqa: E402

HAVE_DASK = importlib.util.find_spec("distributed") is not None
needs_dask = pytest.mark.skipif(
    not HAVE_DASK and not os.environ.get("WMR_REQUIRE_DASK"),
    reason="dask.distributed not installed (pip install -e "
    "'.[cluster]'); WMR_REQUIRE_DASK makes this a failure",
)
# batched runs equal single runs to 1e-12 relative (wmr.batch: bit for bit but for NumPy's
# arctan and the order of the metric sums, ~1e-16 x log(samples)); 1e-12 leaves that margin
REL = 1e-12
BASE = ["paper-velocity", "--duration", "0.3", "--no-figures"]


def sweep(tmp_path: Path, *args: str, out: str = "out") -> tuple[int, Path]:
    code = main(["sweep", *args, "--out", str(tmp_path / out)])
    return code, tmp_path / out


def table(out: Path):
    return pq.read_table(out / "results.parquet")


def single_metrics(sc) -> dict:
    return metrics.compute(loop.run(sc, "ideal", progress=False))


def close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=REL, abs_tol=1e-300)


def test_grid_2x2_writes_four_rows_that_ran_those_scenarios(tmp_path, capsys):
    code, out = sweep(
        tmp_path,
        "paper-velocity",
        "--duration",
        "0.3",
        "--workers",
        "1",
        "--grid",
        "controller.kp=2,5",
        "--grid",
        "observer.gamma=4,16",
    )
    assert code == 0
    t = table(out)
    rows = t.to_pylist()
    assert [(r["run"], r["point"], r["controller.kp"], r["observer.gamma"]) for r in rows] == [
        (0, 0, 2.0, 4.0),
        (1, 1, 2.0, 16.0),
        (2, 2, 5.0, 4.0),
        (3, 3, 5.0, 16.0),
    ]
    assert all(r["status"] == "completed" and r["error"] is None for r in rows)
    # each row is the run of its scenario, built here without the sweep's TOML path
    base = presets.get("paper-velocity").with_duration(0.3)
    for r in rows:
        kp, g = r["controller.kp"], r["observer.gamma"]
        sc = replace(
            base,
            gains=Gains(kp=(kp, kp), kd=base.gains.kd),
            observer=replace(base.observer, gamma=(g, g)),
        )
        want = single_metrics(sc)
        for k in ("rms_de_v", "rms_de_w", "final_abs_de_v", "rms_dob_error_w"):
            assert close(r[k], want[k]), (k, r[k], want[k])
    # the gain changes the result (so the column is not just a label): kp 2 vs 5
    assert rows[0]["rms_de_v"] != rows[2]["rms_de_v"]
    # the CSV beside it holds the same table
    csv = pcsv.read_csv(out / "results.csv")
    assert csv.column_names == t.column_names
    for name in ("run", "controller.kp", "observer.gamma", "rms_de_v", "final_abs_de_w"):
        assert csv.column(name).to_pylist() == t.column(name).to_pylist()
    assert {"sweep-controller.kp.png", "sweep-observer.gamma.png", "sweep.toml"} <= {
        p.name for p in out.iterdir()
    }
    # sweep.toml reproduces the sweep exactly, and is in the Parquet metadata too
    text = (out / "sweep.toml").read_text()
    assert t.schema.metadata[b"wmr_sweep_toml"].decode() == text
    code, again = sweep(tmp_path, str(out / "sweep.toml"), "--workers", "2", out="again")
    assert code == 0
    assert table(again).equals(t)
    assert (again / "results.csv").read_bytes() == (out / "results.csv").read_bytes()
    assert "4 runs (4 completed, 0 diverged, 0 failed)" in capsys.readouterr().out


MC = [
    *BASE,
    "--sample",
    "controller.kp=loguniform(1, 10)",
    "--sample",
    "disturbance.0.frequency_hz=uniform(5, 20)",
    "--sample",
    "noise.seed=int_uniform(0, 1000)",
    "--samples",
    "6",
    "--seed",
    "7",
]


def _mc_noise_on(tmp_path) -> Path:
    """The Monte Carlo scenario: paper-velocity with measurement noise (so noise.seed
    matters), as a file."""
    base = presets.get("paper-velocity")
    sc = replace(base, noise=S.MeasurementNoise(v=0.01, omega=0.01, seed=0))
    path = tmp_path / "noisy.toml"
    path.write_text(S.dumps(sc))
    return path


@needs_dask
def test_monte_carlo_is_identical_on_rerun_and_across_executors(tmp_path):
    scen = str(_mc_noise_on(tmp_path))
    args = [scen, *MC[1:]]
    outs = []
    for name, extra in (
        ("procs", ["--workers", "2"]),
        ("procs2", ["--workers", "2"]),
        ("dask", ["--dask", "--workers", "2"]),
    ):
        code, out = sweep(tmp_path, *args, *extra, out=name)
        assert code == 0
        outs.append(out)
    first = table(outs[0])
    for out in outs[1:]:
        assert table(out).equals(first)
        assert (out / "results.csv").read_bytes() == (outs[0] / "results.csv").read_bytes()
    rows = first.to_pylist()
    # the draws are the documented ones: axis k from SeedSequence(seed).spawn(K)[k]
    kids = np.random.SeedSequence(7).spawn(3)
    g = [np.random.Generator(np.random.PCG64(k)) for k in kids]
    kp = np.exp(g[0].uniform(math.log(1), math.log(10), 6))
    fr = g[1].uniform(5, 20, 6)
    seeds = g[2].integers(0, 1000, 6, endpoint=True)
    assert [r["controller.kp"] for r in rows] == kp.tolist()
    assert [r["disturbance.0.frequency_hz"] for r in rows] == fr.tolist()
    assert [r["noise.seed"] for r in rows] == seeds.tolist()
    assert first.schema.field("noise.seed").type == pa.int64()
    # and each row ran its draws: run 3 alone equals its row
    sc = S.load(scen).with_duration(0.3)
    r = rows[3]
    sc = replace(
        sc,
        gains=Gains(kp=(r["controller.kp"],) * 2, kd=sc.gains.kd),
        disturbances=(
            replace(sc.disturbances[0], frequency_hz=r["disturbance.0.frequency_hz"]),
            *sc.disturbances[1:],
        ),
        noise=replace(sc.noise, seed=r["noise.seed"]),
    )
    want = single_metrics(sc)
    assert close(r["rms_de_v"], want["rms_de_v"]) and close(r["rms_de_w"], want["rms_de_w"])
    # another seed draws other values
    code, other = sweep(tmp_path, *args[:-1], "8", "--workers", "1", out="seed8")
    assert code == 0
    assert table(other).column("controller.kp").to_pylist() != kp.tolist()


def test_a_diverging_run_is_a_row_with_its_error_and_the_sweep_finishes(tmp_path, capsys):
    # kp = 1e7 N s/m: kp dt / m_w = 2000 >> 2, the discrete loop is unstable and the yaw rate
    # leaves the ideal plant's envelope within a few dozen steps; the runs around it are fine
    code, out = sweep(
        tmp_path, *BASE, "--grid", "controller.kp=3.5,1e7,5", "--workers", "1", "--batch-size", "3"
    )
    assert code == 0
    rows = table(out).to_pylist()
    assert [r["status"] for r in rows] == ["completed", "diverged", "completed"]
    assert rows[1]["error"].startswith("diverged at t = ")
    assert "envelope" in rows[1]["error"]
    assert rows[0]["error"] is None and rows[2]["error"] is None
    for r in rows:  # never NaN in a result: a metric is a finite number or empty
        assert all(v is None or not isinstance(v, float) or math.isfinite(v) for v in r.values())
    assert "(2 completed, 1 diverged, 0 failed)" in capsys.readouterr().out


RESUME = [
    *BASE,
    "--sample",
    "controller.kp=uniform(1, 10)",
    "--samples",
    "8",
    "--seed",
    "1",
    "--batch-size",
    "2",
    "--workers",
    "1",
]
KILLER = """
import os, signal, sys
from wmr.sweep import results
write = results.State.write
done = []
def killing_write(self, outcome, runs):
    write(self, outcome, runs)
    done.append(outcome.batch)
    if len(done) == 2:  # two parts kept: die as a SIGKILL does, with no cleanup at all
        os.kill(os.getpid(), signal.SIGKILL)
results.State.write = killing_write
from wmr.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_resume_after_sigkill_skips_finished_runs_and_gives_the_same_table(tmp_path, monkeypatch):
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-c", KILLER, "sweep", *RESUME, "--out", str(out)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == -9, proc.stderr
    state = tmp_path / ".out.sweep"
    parts = sorted((state / "parts").glob("batch-*.parquet"))
    assert len(parts) == 2 and not out.exists()
    finished = sorted(i for p in parts for i in pq.read_table(p).column("run").to_pylist())
    assert len(finished) == 4

    # without --resume: refused, nothing changed
    assert main(["sweep", *RESUME, "--out", str(out)]) == 2
    # --resume of another sweep (seed 2): refused
    other = list(RESUME)
    other[other.index("--seed") + 1] = "2"
    assert main(["sweep", *other, "--out", str(out), "--resume"]) == 2
    assert sorted((state / "parts").glob("batch-*.parquet")) == parts

    ran = []
    real = runner.run_batch

    def spy(task):
        ran.extend(task.indices)
        return real(task)

    monkeypatch.setattr(runner, "run_batch", spy)
    assert main(["sweep", *RESUME, "--out", str(out), "--resume"]) == 0
    assert sorted(ran) == sorted(set(range(8)) - set(finished))  # only the unfinished runs
    assert not state.exists()
    ran.clear()
    code, whole = sweep(tmp_path, *RESUME, out="whole")
    assert code == 0 and sorted(ran) == list(range(8))
    assert table(out).equals(table(whole))
    assert (out / "results.csv").read_bytes() == (whole / "results.csv").read_bytes()


def test_a_structural_key_splits_the_batches_and_each_run_is_its_own(tmp_path, capsys):
    """observer.kind selects code: dob and none cannot share a batch, so they run apart (and
    controller.anti_windup, a default that to_dict leaves out, is a key all the same)."""
    code, out = sweep(
        tmp_path,
        *BASE,
        "--grid",
        "observer.kind=dob,none",
        "--grid",
        "controller.kp=2,5",
        "--grid",
        "controller.anti_windup=none",
        "--batch-size",
        "4",
        "--workers",
        "1",
    )
    assert code == 0
    assert "in 2 batches" in capsys.readouterr().out
    base = presets.get("paper-velocity").with_duration(0.3)
    rows = table(out).to_pylist()
    assert [r["observer.kind"] for r in rows] == ["dob", "dob", "none", "none"]
    for r in rows:
        sc = replace(
            base,
            observer=replace(base.observer, kind=r["observer.kind"]),
            gains=Gains(kp=(r["controller.kp"],) * 2, kd=base.gains.kd),
        )
        assert close(r["rms_de_v"], single_metrics(sc)["rms_de_v"])
    assert rows[0]["rms_dob_error_v"] != rows[2]["rms_dob_error_v"]  # the observer mattered


def test_a_batch_mixing_structures_is_refused_before_anything_is_written(
    tmp_path, capsys, monkeypatch
):
    import wmr.batch

    monkeypatch.setattr(wmr.batch, "group", lambda scs, plant=None: [list(range(len(scs)))])
    code, out = sweep(
        tmp_path, *BASE, "--grid", "observer.kind=dob,none", "--workers", "1", "--batch-size", "2"
    )
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("wmr: error: observer.kind: ")
    assert err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_keep_traces_n_keeps_runs_spread_over_the_sweep(tmp_path):
    code, out = sweep(
        tmp_path, *BASE, "--grid", "controller.kp=1,2,3,4,5", "--keep-traces", "2", "--workers", "1"
    )
    assert code == 0
    names = table(out).column("trace").to_pylist()
    assert names[0] == "traces/run-000000.npz" and names[4] == "traces/run-000004.npz"
    assert names[1:4] == [None, None, None]
    from wmr.trace import Trace

    tr = Trace.load(out / names[4])
    base = presets.get("paper-velocity").with_duration(0.3)
    want = loop.run(replace(base, gains=Gains(kp=(5.0, 5.0), kd=base.gains.kd)), "ideal")
    assert len(tr) == len(want)
    np.testing.assert_allclose(tr["v"], want["v"], rtol=REL, atol=0)


def test_a_mujoco_sweep_sets_the_robot_per_run(tmp_path):
    """robot.payload_mass reaches the MuJoCo model of each run: the rows equal single runs."""
    code, out = sweep(
        tmp_path,
        *BASE,
        "--plant",
        "mujoco",
        "--grid",
        "robot.payload_mass=0.5,3.0",
        "--workers",
        "1",
    )
    assert code == 0
    rows = table(out).to_pylist()
    base = presets.get("paper-velocity").with_duration(0.3)
    for r in rows:
        sc = replace(base, robot=replace(base.robot, payload_mass=r["robot.payload_mass"]))
        want = metrics.compute(loop.run(sc, "mujoco", progress=False))
        # MuJoCo's batch steps each simulation as a loop over MjData does: the same arithmetic
        assert close(r["rms_de_v"], want["rms_de_v"]), (r["rms_de_v"], want["rms_de_v"])
    assert rows[0]["rms_de_v"] != rows[1]["rms_de_v"]  # 2.5 kg more on the robot shows


BAD = [
    (["--grid", "controller.kpp=1,2"], "grid.controller.kpp: ", "did you mean controller.kp"),
    (
        ["--grid", "robot.wheel_frictio=0.5"],
        "grid.robot.wheel_frictio: ",
        "did you mean robot.wheel_friction",
    ),
    (
        ["--sample", "noise.seed=normal(1, 2)", "--samples", "3"],
        "sample.noise.seed: ",
        "takes an integer",
    ),
    (
        ["--sample", "controller.kp=uniform(-1, 2)", "--samples", "3"],
        "sample.controller.kp: ",
        "reaches -1.0",
    ),
    # a normal that reaches below 0 (mu - 8 sigma = -15): refused up front, whatever the
    # number of samples or the seed (it was refused only when a draw fell below 0)
    (
        ["--sample", "controller.kp=normal(1, 2)", "--samples", "3"],
        "sample.controller.kp: ",
        "normal(1.0, 2.0) reaches -15.0, which the scenario refuses",
    ),
    (["--grid", "observer.kind=dob,nonesuch"], "grid.observer.kind: ", "'nonesuch'"),
    (
        ["--sample", "controller.kp=gauss(1, 2)", "--samples", "3"],
        "sample.controller.kp: ",
        "unknown distribution 'gauss'",
    ),
    (["--sample", "controller.kp=uniform(1, 2)"], "samples: ", "--samples N"),
    (
        ["--grid", "controller.kp=1", "--grid", "controller.kp.0=2"],
        "grid.controller.kp: ",
        "overlaps",
    ),
    (["--keep-traces", "some"], "keep_traces: ", "none, all"),
    (["--workers", "0"], "workers: ", ">= 1"),
    (["--scheduler", "no-port-here"], "scheduler: ", "tcp://host:8786"),
]


@pytest.mark.parametrize(("args", "head", "words"), BAD, ids=[" ".join(b[0]) for b in BAD])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, args, head, words):
    if args[0] == "--scheduler" and not HAVE_DASK and not os.environ.get("WMR_REQUIRE_DASK"):
        pytest.skip("dask.distributed not installed")
    code, out = sweep(tmp_path, *BASE, *args)
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"wmr: error: {head}") and words in err, err
    assert err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []  # no output, no resume state beside it


@needs_dask
def test_an_unreachable_scheduler_is_one_line_and_nothing_written(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a port nobody listens on: bound, never listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        code, out = sweep(tmp_path, *BASE, "--scheduler", f"tcp://127.0.0.1:{port}")
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("wmr: error: scheduler: cannot reach ")
    assert err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


# --- the texts of values and distributions, and sweep.toml -----------------------------------


def test_distribution_texts_read_back_and_draw_in_their_support():
    rng = np.random.default_rng(0)
    for text, lo, hi in (
        ("uniform(2, 3)", 2, 3),
        ("loguniform(1e-3, 10)", 1e-3, 10),
        ("int_uniform(-2, 2)", -2, 2),
    ):
        d = D.parse_distribution(text, "sample.x")
        assert D.parse_distribution(d.text, "sample.x") == d
        x = np.array(d.draw(rng, 4000))
        assert x.min() >= lo and x.max() <= hi
    ints = D.parse_distribution("int_uniform(-2, 2)", "f").draw(rng, 1000)
    assert set(ints) == {-2, -1, 0, 1, 2}  # both ends included (P(one missing) < 5 x 0.8^1000)
    logs = np.log10(D.parse_distribution("loguniform(1e-3, 10)", "f").draw(rng, 4000))
    # log-uniform: a quarter of the decades (-3..-2) holds a quarter of the draws; binomial
    # sd sqrt(4000 x 0.25 x 0.75) = 27 draws, so 5 sd is +-137 around 1000
    assert abs(np.sum(logs < -2) - 1000) < 137
    assert D.parse_distribution('choice(dob, "none", 3)', "f").args == ("dob", "none", 3)
    assert D.parse_values("linspace(0, 1, 5)", "f") == (0.0, 0.25, 0.5, 0.75, 1.0)
    assert D.parse_values("geomspace(1, 100, 3)", "f") == (1.0, 10.0, 100.0)
    assert D.parse_values("[1, 2], [3, 4]", "f") == ([1, 2], [3, 4])


def test_sweep_toml_reads_back_to_the_same_spec():
    import tomllib

    sc = presets.get("paper-circle").with_duration(2.0)
    spec = Sp.build(
        sc,
        ["controller.rho.1=0.5,1.0", "observer.kind=dob,eso"],
        ["robot.wheel_friction=uniform(0.5, 1.0)", "noise.seed=choice(1, 2)"],
        samples=4,
        seed=11,
        plant="mujoco",
        batch_size=3,
        keep_traces=2,
    )
    back = Sp.loads(tomllib.loads(Sp.dumps(spec)))
    assert back == spec
    assert Sp.dumps(back) == Sp.dumps(spec)
