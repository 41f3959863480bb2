"""A hostile but fair user against the ``wmr`` command (issue 11).

Every case asserts the exit status, a one-line message naming the field or the cause (no
traceback) and what is on disk afterwards: nothing new, the complete previous result, or the
partial trace of a diverged run. Classes: numbers beyond the float range, input encoding,
file-system faults (no space, read-only, names too long, ``wmr bench --json``), output
directories (stale partial directories of killed runs, a directory another run filled
meanwhile), diverged runs and hostile command-line values; then signals (subprocesses:
SIGINT, SIGTERM, SIGHUP, a double SIGINT, a signal during a ``--force`` replacement),
concurrent runs into one ``--out``, and a hypothesis test of random scenario files and
arguments.

Everything runs in-process (``wmr.cli.main``) except where a signal or a second process needs
a subprocess. A divergence is produced by a stand-in for ``wmr.loop.run`` that runs the real
loop for part of the scenario and raises the DivergedError the loop raises, carrying that
finite partial trace: the CLI's handling is tested without depending on which gains diverge.
"""

from __future__ import annotations

import dataclasses
import errno
import fcntl
import hashlib
import importlib
import importlib.util
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wmr import cli, loop, scenario
from wmr.errors import EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_INTERRUPTED, DivergedError
from wmr.outputs import interrupts, outdir, pathnames
from wmr.scenario import presets
from wmr.trace import Trace

ROOT = Path(__file__).resolve().parents[1]
HUGE = "1" + "0" * 400  # an integer TOML reads exactly and no float can hold
BASE = scenario.dumps(presets.get("paper-velocity").with_duration(0.02))
REAL_RUN = loop.run


def _cli(capsys, *argv) -> tuple[int, str, str]:
    rc = cli.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _unwarned(err: str) -> str:
    """``err`` less the line that says before a run that absurd gains are predicted unstable
    (wmr.analysis.stability; tests/test_stability.py): a warning, not one of these errors."""
    warn = "wmr: warning: controller: sampled loop "
    return "".join(x for x in err.splitlines(keepends=True) if not x.startswith(warn))


def _assert_one_line(err: str, *needles: str, prefix: str = "wmr: error: ") -> None:
    assert err.endswith("\n") and err.count("\n") == 1, f"not one line: {err!r}"
    assert err.startswith(prefix), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, f"{needle!r} not in {err!r}"


def _tree(root: Path) -> dict[str, str | None]:
    """Every path under ``root`` (hidden ones too) -> SHA-256 of a file, None for a directory."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = None if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _set(text: str, key: str, value: str) -> str:
    """``text`` with the first ``key = ...`` line's value replaced."""
    new, n = re.subn(rf"(?m)^{re.escape(key)} = .*$", lambda m: f"{key} = {value}", text, count=1)
    assert n == 1, key
    return new


def _finite_trace(trace: Trace) -> bool:
    return all(np.all(np.isfinite(trace[k])) for k in trace.names)


def _strict_json(path: Path) -> dict:
    """metrics.json parsed with NaN / Infinity refused: no silent non-finite number."""

    def bad(token):
        raise AssertionError(f"{path}: non-finite {token}")

    return json.loads(path.read_text(), parse_constant=bad)


# --- stand-ins ----------------------------------------------------------------------------------

CAUSE = "non-finite v (test stand-in)"


def diverging_run(at: float = 0.01, only: str | None = None, trace: bool = True):
    """A ``wmr.loop.run`` that diverges at ``at`` [s] as the loop does: it runs the real loop
    up to the step before and raises DivergedError(at, step, cause, that partial trace), for
    scenario ``only`` or every scenario."""

    def run(sc, plant="ideal", **kw):
        if only is not None and sc.name != only:
            return REAL_RUN(sc, plant, **kw)
        part = REAL_RUN(sc.with_duration(at - sc.control_dt), plant, **kw)
        raise DivergedError(at, round(at / sc.control_dt), CAUSE, part if trace else None)

    return run


def _check_partial(
    out: Path, at: float | None = 0.01, trace_name: str = "trace.npz", cause: str | None = CAUSE
) -> dict:
    """``out`` holds a diverged run: metrics.json with status diverged, its time and cause,
    and the metrics of the finite partial trace, which ends at the last good step before
    ``at`` (None: any time)."""
    rec = _strict_json(out / "metrics.json")
    assert rec["status"] == "diverged" and (cause is None or rec["cause"] == cause)
    if at is not None:
        assert rec["diverged_at"] == at
    tr = Trace.load(out / trace_name)
    dt = tr.meta["control_dt"] * tr.meta["record_every"]
    # the last sample is the last recorded step before the bad one (1e-9: t = k dt rounding)
    assert _finite_trace(tr) and 0 < rec["diverged_at"] - tr["t"][-1] <= dt * (1 + 1e-9)
    # the metrics are those of the partial trace (1e-12: the same definition, up to the order
    # in which a rewritten wmr.analysis.metrics might sum)
    assert rec["rms_de_v"] == pytest.approx(float(np.sqrt(np.mean(tr["de_v"] ** 2))), rel=1e-12)
    return rec


# --- the table ----------------------------------------------------------------------------------


@dataclasses.dataclass
class Case:
    """One hostile input. ``argv`` and ``setup`` get the case's directory (the working
    directory); ``check`` gets (directory, tree before, stdout); None: nothing changed."""

    id: str
    argv: Callable[[Path], list]
    needles: tuple[str, ...]
    rc: int = EXIT_BAD_INPUT
    setup: Callable | None = None  # (directory, monkeypatch) -> None
    check: Callable | None = None


def toml_case(id: str, text: str | bytes, needles, **kw) -> Case:
    """A case running ``wmr run s.toml`` with ``text`` as the file."""
    data = text if isinstance(text, bytes) else text.encode()

    def setup(d: Path, mp):
        (d / "s.toml").write_bytes(data)

    return Case(
        id,
        lambda d: ["run", d / "s.toml", "--out", d / "out", "--no-figures"],
        tuple(needles),
        setup=setup,
        **kw,
    )


def _previous(d: Path, mp=None) -> None:
    """A complete earlier result in d/out."""
    (d / "out").mkdir()
    (d / "out" / "metrics.json").write_text('{"earlier": true}\n')
    (d / "out" / "trace.npz").write_bytes(b"earlier trace")


def _patch(spec: str, factory):
    """A setup that replaces ``module:owner.attr`` by ``factory(real, directory)``."""
    module, _, dotted = spec.partition(":")

    def setup(d: Path, mp):
        *owners, attr = dotted.split(".")
        obj = importlib.import_module(module)
        for name in owners:
            obj = getattr(obj, name)
        mp.setattr(obj, attr, factory(getattr(obj, attr), d))

    return setup


def _raise_on(errno_: int, when: Callable[[tuple, dict], bool]):
    """A replacement that raises OSError(errno_) when ``when(args, kwargs)``, else calls the
    real one."""

    def factory(real, d):
        def fn(*a, **k):
            if when(a, k):
                raise OSError(errno_, os.strerror(errno_), str(a[-1]) if a else None)
            return real(*a, **k)

        return fn

    return factory


def _both(*setups):
    def setup(d, mp):
        for s in setups:
            s(d, mp)

    return setup


def _unchanged_but(*names):
    """A check: the tree equals the one before except that ``names`` (relative) were added."""

    def check(d, before, out):
        after = _tree(d)
        assert {k: v for k, v in after.items() if k in before} == before
        new = {k.split("/")[0] for k in set(after) - set(before)}
        assert new <= set(names), new

    return check


def _no_good_sample(d, before, out):
    assert sorted(p.name for p in (d / "out").iterdir()) == ["metrics.json", "scenario.toml"]
    rec = _strict_json(d / "out" / "metrics.json")
    assert rec["status"] == "diverged" and "rms_de_v" not in rec


def _compare_partial(d, before, out):
    assert _check_partial(d / "out", trace_name="trace-ideal.npz")["plant"] == "ideal"
    assert not (d / "out" / "trace-mujoco.npz").exists()  # not run after the divergence


def _wrote_completed(d, before, out):
    rec = _strict_json(d / "out" / "metrics.json")
    assert rec["status"] == "completed"
    assert not [p for p in d.iterdir() if ".partial-" in p.name or ".old-" in p.name]


OVERFLOW = [  # (id, key, value, needle): each number beyond the float range, named
    ("huge-int-duration", "duration", HUGE, "duration"),
    ("huge-negative-duration", "duration", "-" + HUGE, "duration"),
    ("huge-int-control-dt", "control_dt", HUGE, "control_dt"),
    ("huge-int-kp", "kp", f"[{HUGE}, 1.0]", "kp"),
    ("huge-negative-kd", "kd", "-" + HUGE, "kd"),
    ("huge-int-gamma", "gamma", f"[8.0, {HUGE}]", "gamma"),
    ("huge-int-frequency", "frequency_hz", HUGE, "frequency_hz"),
    ("huge-int-amplitude", "amplitude", "-" + "9" * 310, "amplitude"),
    ("huge-int-reference-v", "v", HUGE, "reference.v"),
    ("huge-int-pose-theta", "pose", f"[0.0, 0.0, {HUGE}]", "pose"),
]
APPENDED = [  # (id, table text appended to BASE, needle)
    ("huge-int-noise", f"[noise]\nv = {HUGE}\n", "noise.v"),
    ("huge-int-robot", f"[robot]\nwheel_friction = {HUGE}\n", "robot.wheel_friction"),
    ("huge-int-event-mass", f"[[event]]\ntime = 0.01\nmass = {HUGE}\n", "mass"),
    ("huge-int-mujoco-timestep", f"[mujoco]\ntimestep = {HUGE}\n", "mujoco.timestep"),
    ("huge-int-floor-size", f"[arena]\nfloor_size = [{HUGE}, 10.0]\n", "floor_size"),
]

CASES: list[Case] = [
    *(toml_case(i, _set(BASE, k, v), [n]) for i, k, v, n in OVERFLOW),
    *(toml_case(i, BASE + "\n" + t, [n]) for i, t, n in APPENDED),
    toml_case(
        "steps-ratio-overflows",
        _set(_set(BASE, "duration", "1e300"), "control_dt", "1e-300"),
        ["duration", "beyond"],
    ),
    toml_case(
        "record-count-beyond-limit", _set(BASE, "duration", "1e12"), ["duration", "record_every"]
    ),
    toml_case(
        "integer-beyond-python-limit",
        _set(BASE, "duration", "9" * 5000),
        ["s.toml", "integer too long"],
    ),
    # input encoding
    toml_case("utf16-file", BASE.encode("utf-16"), ["s.toml", "not UTF-8"]),
    toml_case(
        "latin1-byte", BASE.replace("Paper", "Pap\xe9r").encode("latin-1"), ["s.toml", "not UTF-8"]
    ),
    toml_case(
        "two-byte-order-marks",
        b"\xef\xbb\xbf\xef\xbb\xbf" + BASE.encode(),
        ["s.toml", "not valid TOML"],
    ),
    toml_case(
        "nested-arrays",
        "x = " + "[" * 50_000 + "]" * 50_000 + "\n" + BASE,
        ["s.toml", "nested too deeply"],
    ),
    toml_case("nul-in-file", BASE + "\x00\n", ["s.toml", "not valid TOML"]),
    Case(
        "device-instead-of-file",
        lambda d: ["run", "/dev/zero", "--out", d / "out"],
        ("/dev/zero", "larger than"),
    ),
    Case(
        "directory-instead-of-file",
        lambda d: ["run", d / "dir.toml", "--out", d / "out"],
        ("dir.toml", "Is a directory"),
        setup=lambda d, mp: (d / "dir.toml").mkdir(),
    ),
    Case(
        "nul-in-scenario-path",
        lambda d: ["run", "a\x00b.toml", "--out", d / "out"],
        ("scenario", "cannot read"),
    ),
    # hostile command-line values
    Case(
        "cli-duration-1e400",
        lambda d: ["run", "paper-velocity", "--duration", "1e400", "--out", d / "out"],
        ("duration", "finite"),
    ),
    Case(
        "cli-duration-huge-int",
        lambda d: ["run", "paper-velocity", "--duration", HUGE, "--out", d / "out"],
        ("duration",),
    ),
    Case(
        "cli-duration-records",
        lambda d: ["run", "paper-velocity", "--duration", "1e300", "--out", d / "out"],
        ("duration", "record_every"),
    ),
    Case(
        "cli-duration-scale-denormal",
        lambda d: [
            "reproduce",
            "--duration-scale",
            "5e-324",
            "--plants",
            "ideal",
            "--out",
            d / "out",
        ],
        ("duration", "control step"),
    ),
    Case(
        "cli-plant-very-long",
        lambda d: ["run", "paper-velocity", "--plant", "p" * 1000, "--out", d / "out"],
        ("plant", "'ideal'"),
    ),
    # output directories and file-system faults
    Case(
        "out-name-too-long",
        lambda d: ["run", "paper-velocity", "--out", d / ("n" * 250)],
        ("out: the name", "250 bytes", "at most"),
    ),
    Case(
        "out-component-too-long",
        lambda d: ["run", "paper-velocity", "--out", d / ("c" * 300) / "out"],
        ("out: the name", "300 bytes", "allows"),
    ),
    Case(
        "out-path-beyond-path-max",
        lambda d: ["run", "paper-velocity", "--out", d / "/".join(["p" * 200] * 25)],
        ("out:", "PATH_MAX"),
    ),
    Case("out-with-nul", lambda d: ["run", "paper-velocity", "--out", "o\x00ut"], ("out:", "NUL")),
    Case(
        "no-space-while-writing-the-trace",
        lambda d: ["run", "paper-velocity", "--duration", "0.01", "--out", d / "out"],
        ("out: cannot write", "trace.npz", "No space left"),
        setup=_patch("wmr.trace:Trace.save", _raise_on(errno.ENOSPC, lambda a, k: True)),
    ),
    Case(
        "no-space-with-force-keeps-previous",
        lambda d: ["run", "paper-velocity", "--duration", "0.01", "--out", d / "out", "--force"],
        ("out: cannot write", "No space left"),
        setup=_both(
            _previous, _patch("wmr.trace:Trace.save", _raise_on(errno.ENOSPC, lambda a, k: True))
        ),
    ),
    Case(
        "read-only-file-system-at-create",
        lambda d: ["run", "paper-velocity", "--duration", "0.01", "--out", d / "out"],
        ("out: cannot create", "Read-only file system"),
        setup=_patch(
            "tempfile:mkdtemp",
            _raise_on(errno.EROFS, lambda a, k: ".partial-" in k.get("prefix", "")),
        ),
    ),
    Case(
        "quota-at-rename-keeps-previous",
        lambda d: [
            "run",
            "paper-velocity",
            "--duration",
            "0.01",
            "--out",
            d / "out",
            "--force",
            "--no-figures",
        ],
        ("out: cannot write", "quota"),
        setup=_both(
            _previous,
            _patch("os:replace", _raise_on(errno.EDQUOT, lambda a, k: ".partial-" in str(a[0]))),
        ),
    ),
    Case(
        "stale-partial-is-named",
        lambda d: ["run", "paper-velocity", "--duration", "0.01", "--out", d / "out"],
        ("out:", ".out.partial-dead0000", "killed", "--force"),
        setup=lambda d, mp: (d / ".out.partial-dead0000").mkdir(),
    ),
    Case(
        "stale-old-holds-previous-output",
        lambda d: ["run", "paper-velocity", "--duration", "0.01", "--out", d / "out"],
        (".out.old-dead0000", "holds the previous output"),
        setup=lambda d, mp: (d / ".out.old-dead0000" / "out").mkdir(parents=True),
    ),
    Case(
        "stale-partial-beside-previous",
        lambda d: ["run", "paper-velocity", "--duration", "0.01", "--out", d / "out"],
        ("exists and is not empty", ".out.partial-dead0000", "overwrite it and remove it"),
        setup=_both(_previous, lambda d, mp: (d / ".out.partial-dead0000").mkdir()),
    ),
    Case(
        "stale-partial-removed-with-force",
        lambda d: [
            "run",
            "paper-velocity",
            "--duration",
            "0.01",
            "--out",
            d / "out",
            "--force",
            "--no-figures",
        ],
        (),
        rc=0,
        setup=lambda d, mp: (d / ".out.partial-dead0000" / "half").mkdir(parents=True),
        check=_wrote_completed,
    ),
    Case(
        "another-run-filled-out-meanwhile",
        lambda d: [
            "run",
            "paper-velocity",
            "--duration",
            "0.01",
            "--out",
            d / "out",
            "--no-figures",
        ],
        ("out:", "another run", "--force"),
        setup=_patch(
            "wmr.loop:run", lambda real, d: lambda *a, **k: (_previous(d), real(*a, **k))[1]
        ),
        check=_unchanged_but("out"),
    ),
    Case(
        "another-run-filled-out-meanwhile-force-replaces",
        lambda d: [
            "run",
            "paper-velocity",
            "--duration",
            "0.01",
            "--out",
            d / "out",
            "--no-figures",
            "--force",
        ],
        (),
        rc=0,
        setup=_patch(
            "wmr.loop:run", lambda real, d: lambda *a, **k: (_previous(d), real(*a, **k))[1]
        ),
        check=_wrote_completed,
    ),
    Case(
        "bench-json-unwritable-place",
        lambda d: ["bench", "--json", "/proc/wmr-bench.json"],
        ("json: cannot write", "/proc/wmr-bench.json"),
    ),
    Case(
        "bench-json-name-too-long",
        lambda d: ["bench", "--json", d / ("j" * 300)],
        ("json:", "longer than"),
    ),
    Case(
        "bench-json-read-only",
        lambda d: ["bench", "--json", d / "b.json"],
        ("json: cannot write", "Read-only file system"),
        setup=_patch("tempfile:mkstemp", _raise_on(errno.EROFS, lambda a, k: True)),
    ),
    Case(
        "bench-json-missing-directory",
        lambda d: ["bench", "--json", d / "no" / "b.json"],
        ("json:", "does not exist"),
    ),
    # diverged runs: exit 3, the partial result written
    Case(
        "diverged-run-writes-partial",
        lambda d: ["run", "paper-circle", "--duration", "1", "--out", d / "out"],
        ("diverged at t = 0.01 s", CAUSE),
        rc=EXIT_DIVERGED,
        setup=_patch("wmr.loop:run", lambda real, d: diverging_run()),
        check=lambda d, before, out: _check_partial(d / "out"),
    ),
    Case(
        "diverged-run-replaces-previous-with-force",
        lambda d: [
            "run",
            "paper-velocity",
            "--duration",
            "1",
            "--out",
            d / "out",
            "--force",
            "--no-figures",
        ],
        ("diverged at t = 0.01 s",),
        rc=EXIT_DIVERGED,
        setup=_both(_previous, _patch("wmr.loop:run", lambda real, d: diverging_run())),
        check=lambda d, before, out: _check_partial(d / "out"),
    ),
    Case(
        "diverged-without-a-good-sample",
        lambda d: ["run", "paper-velocity", "--duration", "1", "--out", d / "out", "--no-figures"],
        ("diverged at t = 0.01 s",),
        rc=EXIT_DIVERGED,
        setup=_patch("wmr.loop:run", lambda real, d: diverging_run(trace=False)),
        check=_no_good_sample,
    ),
    toml_case(
        "real-divergence-ideal-absurd-gains",
        _set(_set(BASE, "kp", "[1e12, 1e12]"), "duration", "1.0"),
        ["diverged at t = "],
        rc=EXIT_DIVERGED,
        check=lambda d, before, out: _check_partial(d / "out", at=None, cause=None),
    ),
    Case(
        "real-divergence-mujoco-huge-disturbance",
        lambda d: ["run", d / "s.toml", "--plant", "mujoco", "--out", d / "out", "--no-figures"],
        ("diverged at t = ",),
        rc=EXIT_DIVERGED,
        setup=lambda d, mp: (d / "s.toml").write_text(
            _set(_set(BASE, "amplitude", "1e7"), "duration", "1.0")
        ),
        check=lambda d, before, out: _check_partial(d / "out", at=None, cause=None),
    ),
    Case(
        "diverged-compare-keeps-the-partial-trace",
        lambda d: ["compare", "paper-velocity", "--duration", "0.5", "--out", d / "out"],
        ("diverged at t = 0.01 s",),
        rc=EXIT_DIVERGED,
        setup=_patch("wmr.loop:run", lambda real, d: diverging_run()),
        check=_compare_partial,
    ),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile_case(case: Case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if case.setup is not None:
        case.setup(tmp_path, monkeypatch)
    before = _tree(tmp_path)
    argv = case.argv(tmp_path)
    rc, out, err = _cli(capsys, *argv)
    err = _unwarned(err)
    assert rc == case.rc, (rc, err)
    if case.rc != 0:
        _assert_one_line(err, *case.needles)
        assert err.count("wmr: error:") == 1 and err.count(" out: ") <= 1  # not nested
    else:
        assert err == "", err
    assert "Traceback" not in out
    if case.check is None:
        assert _tree(tmp_path) == before  # nothing written, the previous result intact
    else:
        case.check(tmp_path, before, out)
    left = [
        p
        for p in tmp_path.rglob(".*")
        if p.name.startswith((".out.partial-", ".out.old-"))
        and str(p.relative_to(tmp_path)) not in before
    ]
    assert not left  # no temporary directory of this run left


def test_table_has_at_least_40_cases():
    assert len(CASES) >= 40 and len({c.id for c in CASES}) == len(CASES)


# --- beyond the table: what a successful hostile input must give -----------------------------


def test_byte_order_mark_is_accepted_and_changes_nothing(tmp_path, capsys):
    """A UTF-8 BOM (Windows editors) is dropped: the run is bit-identical to the same file
    without it."""
    plain, bom = tmp_path / "plain.toml", tmp_path / "bom.toml"
    plain.write_text(BASE)
    bom.write_bytes(b"\xef\xbb\xbf" + BASE.encode())
    for f in (plain, bom):
        rc, _, err = _cli(capsys, "run", f, "--out", tmp_path / f.stem, "--no-figures")
        assert rc == 0, err
    a, b = Trace.load(tmp_path / "plain" / "trace.npz"), Trace.load(tmp_path / "bom" / "trace.npz")
    assert len(a) == 21 and a.equal(b)
    assert scenario.load(bom) == scenario.load(plain)


def test_long_scenario_name_gets_a_short_deterministic_default_directory(
    tmp_path, capsys, monkeypatch
):
    """A 300-character (600-byte) name would exceed NAME_MAX as results/<name>-ideal: the
    default is cut to 100 bytes plus a hash, the same every time, and distinct names that
    share the cut stay distinct."""
    monkeypatch.chdir(tmp_path)
    made = []
    for last in "AB":
        name = "\u03a9" * 299 + last
        f = tmp_path / f"{last}.toml"
        f.write_text(_set(BASE, "name", json.dumps(name)))
        rc, _, err = _cli(capsys, "run", f, "--no-figures")
        assert rc == 0, err
        (d,) = set((tmp_path / "results").iterdir()) - set(made)
        made.append(d)
        assert d.name.endswith("-ideal") and len(os.fsencode(d.name)) <= 100 + len("-ideal")
        assert d.name == f"{pathnames.safe_name(name)}-ideal"
        rc, _, err = _cli(capsys, "run", f, "--no-figures")  # deterministic: the same place
        assert rc == 2 and "--force" in err
    assert made[0].name != made[1].name


def test_undefined_metric_is_left_out_and_named_not_null(tmp_path, capsys, monkeypatch):
    """A metric that is not finite (undefined on a short partial trace, or overflowing) is
    absent from metrics.json and listed under "undefined", never written as null or NaN."""
    from wmr.analysis import metrics

    real = metrics.compute

    def compute(trace):
        values = real(trace)
        values["rms_de_v"] = math.nan
        values["final_abs_de_v"] = math.inf
        return values

    monkeypatch.setattr(metrics, "compute", compute)
    monkeypatch.setattr(loop, "run", diverging_run())
    rc, _, err = _cli(capsys, "run", "paper-velocity", "--out", tmp_path / "o", "--no-figures")
    assert rc == EXIT_DIVERGED, err
    rec = _strict_json(tmp_path / "o" / "metrics.json")
    assert rec["undefined"] == ["rms_de_v", "final_abs_de_v"]
    assert "rms_de_v" not in rec and "final_abs_de_v" not in rec
    assert all(v is not None for v in rec.values()) and "rms_de_w" in rec


@pytest.mark.slow
def test_reproduce_records_a_divergence_per_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(loop, "run", diverging_run(at=0.005, only="paper-circle"))
    rc, out, err = _cli(
        capsys,
        "reproduce",
        "--plants",
        "ideal",
        "--duration-scale",
        "0.002",
        "--no-video",
        "--out",
        tmp_path / "r",
    )
    # the report of many runs is complete: exit 0, the divergence named on stderr and in it
    assert rc == 0
    assert err.splitlines()[-1].startswith(
        "wmr: note: paper-circle [ideal] diverged at t = 0.005 s"
    )
    _check_partial(tmp_path / "r" / "paper-circle-ideal", at=0.005)
    done = _strict_json(tmp_path / "r" / "tuned-circle-ideal" / "metrics.json")
    assert done["status"] == "completed"
    report = (tmp_path / "r" / "report.md").read_text()
    assert "paper-circle [ideal] diverged at t = 0.005 s" in report


def test_bench_json_no_space_at_the_end_leaves_no_file(tmp_path, capsys, monkeypatch):
    """The results are printed; the JSON cannot be written (full disk): one line naming the
    file, exit 2, and neither the file nor a temporary file is left."""
    from wmr.bench import command as bench

    monkeypatch.setattr(bench, "SECTIONS", {"ideal": lambda repeat: {"steps_per_s": 1.5}})

    class Full:
        def __init__(self, fd, mode):
            os.close(fd)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def write(self, text):
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(bench.os, "fdopen", Full)
    target = tmp_path / "b.json"
    assert bench.main(["--only", "ideal", "--json", str(target)]) == 2
    cap = capsys.readouterr()
    assert "steps_per_s" in cap.out
    _assert_one_line(cap.err, "json: cannot write", "b.json", "No space left")
    assert list(tmp_path.iterdir()) == []


def test_a_live_partial_directory_is_not_called_stale(tmp_path, capsys):
    """A partial directory whose writer is alive (it holds the lock) belongs to a running
    run: it is not named, not removed, and does not block this run."""
    live = tmp_path / ".out.partial-live0000"
    live.mkdir()
    fd = os.open(live, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert outdir.stale_partials(tmp_path / "out") == []
        rc, _, err = _cli(
            capsys,
            "run",
            "paper-velocity",
            "--duration",
            "0.01",
            "--out",
            tmp_path / "out",
            "--no-figures",
            "--force",
        )
        assert rc == 0, err
        assert live.is_dir()
    finally:
        os.close(fd)
    assert outdir.stale_partials(tmp_path / "out") == [live]  # its writer gone: stale


@pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("mount") is None, reason="mounting a tmpfs needs root"
)
def test_really_full_and_read_only_file_systems(tmp_path, capsys):
    """The same faults on real small file systems (where this test may mount them)."""
    full, ro = tmp_path / "full", tmp_path / "ro"
    for d, opts in ((full, "size=16k"), (ro, "ro,size=16k")):
        d.mkdir()
        if (
            subprocess.run(
                ["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(d)], capture_output=True
            ).returncode
            != 0
        ):
            pytest.skip("cannot mount a tmpfs here")
    try:
        rc, out, err = _cli(
            capsys, "run", "paper-velocity", "--duration", "1", "--out", full / "out"
        )
        assert rc == 2
        _assert_one_line(err, "out: cannot write", str(full / "out"), "No space left")
        assert list(full.iterdir()) == []
        rc, out, err = _cli(capsys, "run", "paper-velocity", "--out", ro / "out")
        _assert_one_line(err, "out: cannot create", "Read-only file system")
        rc, out, err = _cli(capsys, "bench", "--json", ro / "b.json")
        _assert_one_line(err, "json: cannot write", "Read-only file system")
    finally:
        for d in (full, ro):
            subprocess.run(["umount", str(d)], capture_output=True)


# --- signals ------------------------------------------------------------------------------------


def test_second_signal_cannot_interrupt_the_cleanup(tmp_path, capsys, monkeypatch):
    """SIGINT during the run, and another SIGINT while the partial directory is being removed
    (the double Ctrl-C): the cleanup completes, nothing is left, exit 130. Deterministic: the
    second signal is sent from inside the removal."""

    def run(*a, **k):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)  # not reached: the handler raises at once
        raise AssertionError("SIGINT was not raised")

    real_rmtree = shutil.rmtree

    def rmtree(path, *a, **k):
        os.kill(os.getpid(), signal.SIGINT)  # the second Ctrl-C, half-way through cleanup
        return real_rmtree(path, *a, **k)

    monkeypatch.setattr(loop, "run", run)
    monkeypatch.setattr(outdir.shutil, "rmtree", rmtree)
    rc, out, err = _cli(capsys, "run", "paper-velocity", "--out", tmp_path / "deep" / "out")
    assert rc == EXIT_INTERRUPTED
    _assert_one_line(err, "SIGINT", "nothing written", prefix="wmr: interrupted")
    assert list(tmp_path.iterdir()) == []  # neither out, its partial, nor the parent made


def test_signal_during_force_replacement_completes_it(tmp_path, capsys, monkeypatch):
    """SIGTERM arrives after the previous output was moved aside, before the new one is
    renamed in: the replacement completes (a half-way state would lose both), then exit 143
    saying the output was written."""
    _previous(tmp_path)
    real_replace = os.replace

    def replace(src, dst):
        if ".partial-" in str(src):
            os.kill(os.getpid(), signal.SIGTERM)
        return real_replace(src, dst)

    monkeypatch.setattr(outdir.os, "replace", replace)
    rc, out, err = _cli(
        capsys,
        "run",
        "paper-velocity",
        "--duration",
        "0.01",
        "--out",
        tmp_path / "out",
        "--force",
        "--no-figures",
    )
    assert rc == 128 + signal.SIGTERM
    _assert_one_line(err, "SIGTERM", "written completely", prefix="wmr: interrupted")
    _wrote_completed(tmp_path, None, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_handlers_are_restored_after_main(capsys):
    before = {s: signal.getsignal(s) for s in interrupts.SIGNALS}
    cli.main(["scenarios"])
    capsys.readouterr()
    assert {s: signal.getsignal(s) for s in interrupts.SIGNALS} == before


def test_an_ignored_signal_stays_ignored(capsys, monkeypatch):
    """``nohup wmr run ...``: SIGHUP was ignored when the command started; wmr does not take
    it over (the run goes on when the terminal closes)."""
    seen = {}

    def scenarios(args):
        seen.update({s: signal.getsignal(s) for s in interrupts.SIGNALS})
        return 0

    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        monkeypatch.setattr(cli, "cmd_scenarios", scenarios)
        assert cli.main(["scenarios"]) == 0
    finally:
        signal.signal(signal.SIGHUP, previous)
    assert seen[signal.SIGHUP] is signal.SIG_IGN
    assert seen[signal.SIGTERM] is not signal.SIG_DFL  # the others are handled


LONG_RUN = _set(_set(BASE, "duration", "3600.0"), "record_every", "1000")


def _start(tmp_path: Path, *argv, script: str | None = None) -> subprocess.Popen:
    cmd = (
        [sys.executable, "-m", "wmr.cli", *map(str, argv)]
        if script is None
        else [sys.executable, "-c", script, *map(str, argv)]
    )
    return subprocess.Popen(
        cmd,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=_default_signals,
    )


def _default_signals() -> None:
    """In the child: the default dispositions (a CI job started in the background inherits
    SIGINT ignored, which wmr rightly keeps ignored)."""
    for s in interrupts.SIGNALS:
        signal.signal(s, signal.SIG_DFL)


def _wait_for(path_glob: Path, proc: subprocess.Popen, limit: float = 120.0) -> None:
    """Until a file matching ``path_glob`` exists (a safety net, not a timing assertion)."""
    deadline = time.monotonic() + limit
    while not list(path_glob.parent.glob(path_glob.name)):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no {path_glob}: {proc.communicate()}")
        time.sleep(0.02)


@pytest.mark.parametrize(
    "signals, force",
    [
        ((signal.SIGINT,), False),
        ((signal.SIGTERM,), False),
        ((signal.SIGHUP,), False),
        ((signal.SIGINT, signal.SIGINT), False),  # double Ctrl-C, back to back
        ((signal.SIGINT,), True),  # during a --force replacement: the previous result stays
    ],
    ids=["SIGINT", "SIGTERM", "SIGHUP", "double-SIGINT", "SIGINT-force"],
)
def test_signal_stops_a_run_leaving_nothing(tmp_path, signals, force):
    (tmp_path / "long.toml").write_text(LONG_RUN)
    if force:
        _previous(tmp_path)
    before = _tree(tmp_path)
    proc = _start(
        tmp_path,
        "run",
        "long.toml",
        "--out",
        "out",
        "--no-figures",
        *(["--force"] if force else []),
    )
    _wait_for(tmp_path / ".out.partial-*", proc)
    for s in signals:
        proc.send_signal(s)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signals[0], (out, err)
    _assert_one_line(
        err, signal.Signals(signals[0]).name, "nothing written", prefix="wmr: interrupted"
    )
    assert _tree(tmp_path) == before  # no partial directory; the previous result intact


RACER = """
import pathlib, sys, time
from wmr import cli, loop
me, peer = map(pathlib.Path, sys.argv[1:3])
real = loop.run
def run(*a, **k):  # both runs are past their output checks before either runs
    me.touch()
    deadline = time.monotonic() + 120
    while not peer.exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    return real(*a, **k)
loop.run = run
sys.exit(cli.main(sys.argv[3:]))
"""


def test_two_concurrent_runs_into_one_new_out_exactly_one_wins(tmp_path):
    """Both runs pass the output check (the directory does not exist yet), then both finish:
    exactly one succeeds, the other gets the --force message, and the directory holds the
    winner's complete result."""
    (tmp_path / "sync").mkdir()
    procs = {
        name: _start(
            tmp_path,
            tmp_path / "sync" / name,
            tmp_path / "sync" / peer,
            "run",
            name,
            "--duration",
            "0.05",
            "--out",
            "out",
            "--no-figures",
            script=RACER,
        )
        for name, peer in (
            ("paper-velocity", "tuned-velocity"),
            ("tuned-velocity", "paper-velocity"),
        )
    }
    results = {name: (p.wait(timeout=180), *p.communicate()) for name, p in procs.items()}
    codes = sorted(rc for rc, _, _ in results.values())
    assert codes == [0, 2], results
    (winner,) = [n for n, (rc, _, _) in results.items() if rc == 0]
    (loser,) = [n for n, (rc, _, _) in results.items() if rc == 2]
    _assert_one_line(results[loser][2], "out:", "another run", "--force")
    rec = _strict_json(tmp_path / "out" / "metrics.json")
    assert rec["scenario"] == winner and rec["status"] == "completed"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "sync"]  # no partial left
    # the whole run is there: 50 steps, t = 50 * 0.001 (1e-12: the rounding of that product)
    assert Trace.load(tmp_path / "out" / "trace.npz")["t"][-1] == pytest.approx(0.05, abs=1e-12)


# --- random scenario files and arguments ----------------------------------------------------


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def _toml(d: dict, prefix: str = "") -> str:
    """A minimal TOML writer for the generated data (any key, any value; invalid TOML is a
    valid test input, too)."""

    def table_list(v):
        return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)

    lines = [
        f"{_toml_key(k)} = {_toml_value(v)}"
        for k, v in d.items()
        if not isinstance(v, dict) and not table_list(v)
    ]
    for k, v in d.items():
        if isinstance(v, dict):
            lines += ["", f"[{prefix}{_toml_key(k)}]", _toml(v, f"{prefix}{_toml_key(k)}.")]
        elif table_list(v):
            for e in v:
                lines += ["", f"[[{prefix}{_toml_key(k)}]]", _toml(e, f"{prefix}{_toml_key(k)}.")]
    return "\n".join(lines) + "\n"


# control_dt and record_every stay as they are: with --duration <= 0.05 s they bound the
# number of steps (a random control_dt of 1e-12 with record_every 10**400 would be valid and
# run for days).
_FIXED = {("control_dt",), ("record_every",)}


def _leaves(d, path=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(d, list) and d and not all(isinstance(x, (int, float)) for x in d):
        for i, v in enumerate(d):
            yield from _leaves(v, path + (i,))
    elif path not in _FIXED:
        yield path


_BASES = {
    n: scenario.to_dict(presets.get(n).with_duration(0.02))
    for n in ("paper-velocity", "paper-circle", "study-step")
}
_PATHS = sorted({(n, p) for n, d in _BASES.items() for p in _leaves(d)}, key=repr)
_VALUES = st.one_of(
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1, 1e-300, 1e300, 5e-324, 10**309, -0.0, 2**63]),
    st.text(max_size=12),
    st.booleans(),
    st.lists(st.floats(-1e6, 1e6), max_size=4),
)


def _scaled(value, factor):
    """``value`` (a number or a list of numbers) times ``factor``: valid, often absurd."""
    if isinstance(value, list):
        return [_scaled(v, factor) for v in value]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return value
    try:
        return value * factor
    except OverflowError:  # an integer beyond the float range, drawn before: keep it
        return value


@st.composite
def _scenario_files(draw) -> bytes:
    """A preset's TOML with up to three fields replaced: by the same value scaled (valid
    input, absurd gains or disturbances included) or by anything at all; sometimes an unknown
    key, a byte order mark or a byte that is not UTF-8."""
    base = draw(st.sampled_from(sorted(_BASES)))
    data = json.loads(json.dumps(_BASES[base]))  # a deep copy
    for _, path in draw(st.lists(st.sampled_from([p for p in _PATHS if p[0] == base]), max_size=3)):
        node = data
        for key in path[:-1]:
            node = node[key]
        if draw(st.booleans()):
            factor = draw(st.sampled_from([0.5, 2.0, 10.0, 1e3, 1e6, 1e12, 1e100, -1.0, 0.0]))
            node[path[-1]] = _scaled(node[path[-1]], factor)
        else:
            node[path[-1]] = draw(_VALUES)
    if draw(st.integers(0, 5)) == 0:
        table = draw(st.sampled_from(["", "reference", "controller", "observer"]))
        key = draw(st.text(min_size=1, max_size=8))
        (data.setdefault(table, {}) if table else data)[key] = draw(_VALUES)
    text = _toml(data).encode()
    prefix = draw(st.sampled_from([b"", b"", b"", b"", b"\xef\xbb\xbf", b"\xff"]))
    return prefix + text


_ARGS = st.fixed_dictionaries(
    {
        "plant": st.sampled_from(["ideal"] * 6 + ["wooden", ""]),
        "duration": st.one_of(
            st.floats(1e-3, 0.05).map(repr),
            st.floats(1e-3, 0.05).map(repr),
            st.sampled_from(["0", "-1", "nan", "inf", "1e400", "ten", HUGE, "0.0001"]),
        ),
        "out": st.sampled_from(["o"] * 4 + ["a/b/o", "", "x" * 300, "o\x00"]),
        "force": st.booleans(),
    }
)


@settings(max_examples=30, suppress_health_check=[HealthCheck.too_slow])
@given(text=_scenario_files(), args=_ARGS)
def test_random_scenarios_and_arguments_never_give_a_traceback(text, args):
    """The CLI either runs (exit 0, a finite trace, status completed), diverges (exit 3, a
    finite partial trace, status diverged) or refuses with exit 2 and one line; nothing is
    ever left half-written, and no exception escapes main()."""
    import contextlib
    import io

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "s.toml").write_bytes(text)
        argv = [
            "run",
            str(d / "s.toml"),
            "--plant",
            args["plant"],
            "--duration",
            args["duration"],
            "--no-figures",
            "--out",
            str(d / args["out"]) if args["out"] else "",
        ]
        if args["force"]:
            argv.append("--force")
        err, out = io.StringIO(), io.StringIO()
        cwd = os.getcwd()
        os.chdir(d)
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
                rc = cli.main(argv)
        finally:
            os.chdir(cwd)
        err, out = err.getvalue(), out.getvalue()
        err = _unwarned(err)
        assert "Traceback" not in err + out
        assert rc in (0, EXIT_BAD_INPUT, EXIT_DIVERGED), (rc, err)
        left = [p.name for p in d.rglob(".*")]
        assert not left, left
        target = d / args["out"]
        if rc == 0:
            assert err == ""
            rec = _strict_json(target / "metrics.json")
            tr = Trace.load(target / "trace.npz")
            assert rec["status"] == "completed" and _finite_trace(tr)
            assert np.all(np.diff(tr["t"]) > 0)
        else:
            assert err.count("\n") == 1 and err.startswith("wmr: error: "), err
            if rc == EXIT_DIVERGED:
                rec = _strict_json(target / "metrics.json")
                assert rec["status"] == "diverged"
                if (target / "trace.npz").exists():
                    assert _finite_trace(Trace.load(target / "trace.npz"))
            else:
                assert sorted(p.name for p in d.iterdir()) == ["s.toml"]  # nothing written
