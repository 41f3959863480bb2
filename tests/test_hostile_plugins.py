"""A hostile plug-in (issue 20, cases 1 and 10): one that calls ``sys.exit()`` wherever wmr
calls it, and one whose return is read as a number but is none.

* ``sys.exit(0)``, ``sys.exit(3)``, ``sys.exit("msg")``, ``sys.exit()`` at import, in the
  constructor or in any call the loop makes (an observer's ``reset``/``estimate``/``update``,
  a tracking law's call, a controller's ``bind``/``reset``/``compute``/``applied``/
  ``record``/``metadata``) is a plug-in error: one line ``wmr: error: ...`` naming the
  plug-in and the step (or the import), exit 2, and on disk exactly what a plug-in that
  raises an ordinary exception there leaves: nothing new (a previous result intact). Through
  the loop API, the batch, a sweep's worker and the environments it is a PluginError; Ctrl-C
  (KeyboardInterrupt) and GeneratorExit are not caught (wmr.control.plugin_values.FAULTS).
* An observer's estimate, a law's commands and a controller's torques are held to one test
  of what a number is (wmr.control.plugin_values.real): ``'0.25'``, bytes, a bool, None, a complex,
  a numpy string, bool or complex, an array are refused the same way; ints, floats, numpy integers
  and floats and Fractions are numbers, and give the run a float 0.0 gives, bit for bit.

Each plug-in is a module written to tmp_path under a name of its own, driven through
``wmr.cli.main`` in-process and through the Python API.
"""

from __future__ import annotations

import itertools
import math
import os
import signal
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from test_hostile import _assert_one_line, _cli, _previous, _tree

from wmr import batch, loop
from wmr import scenario as S
from wmr.batch.fallback import run_one
from wmr.control.checks import checked_torques
from wmr.control.plugin_values import FAULTS, RETURNS, Checked, numbers, real, what
from wmr.errors import EXIT_BAD_INPUT, EXIT_INTERRUPTED, PluginError
from wmr.sweep.worker import Task, run_batch

AT = 3  # the control step at which a plug-in misbehaves (its call number AT + 1)
T_AT = "t = 0.003 s"  # AT x control_dt (1 ms)
_SEQ = itertools.count()

# The plug-ins: two observers (estimate 0: observer.kind = "none"), Obs a wmr.api.Observer
# (the loop calls its step(), which calls update() and estimate()), Plain one with only the
# protocol's three methods (the loop calls them one by one); a tracking law (Kanayama's); a
# controller (eq. 22 without an observer) that records a signal. Each method calls
# fault(<its place>, n) with its call count n: fault() runs FAULT where WHERE is the place, at
# the first call of a method called once per run (ONCE), else at call AT + 1. RET(place, n,
# value) is what a method returns: RETURN, at call AT + 1 on, where RETURN_AT names it.
SOURCE = """
import math
import os
import signal
import sys
from fractions import Fraction

import numpy as np

from wmr.api import Controller, Observer, TrackingLaw

WHERE = {where!r}
AT = {at}
ONCE = {{"import", "Obs.__init__", "Ctl.__init__", "obs.reset", "ctl.reset", "bind", "metadata"}}
RETURN_AT = {return_at!r}


def fault(where, n):
    if where == WHERE and n > (0 if where in ONCE else AT):
        {fault}


def RET(where, n, value):
    if where == RETURN_AT and n > AT:
        return {ret}
    return value


fault("import", 1)


class Plain:
    def __init__(self, m, dt):
        fault("Obs.__init__", 1)
        self.n = dict.fromkeys(("reset", "estimate", "update"), 0)

    def _count(self, name):
        self.n[name] += 1
        fault(("obs." if name == "reset" else "plain.") + name, self.n[name])
        return self.n[name]

    def reset(self, de0):
        self._count("reset")

    def estimate(self, de):
        return RET("estimate", self._count("estimate"), 0.0)

    def update(self, tau, de):
        self._count("update")


class Obs(Plain, Observer):
    def __init__(self, m, dt):
        Observer.__init__(self, m, dt)
        Plain.__init__(self, m, dt)

    def estimate(self, de):
        n = self.n["estimate"] = self.n["estimate"] + 1
        fault("obs.estimate", n)
        return RET("estimate", n, 0.0)


class Law(TrackingLaw):
    def __init__(self, kx, ky, kth):
        self.kx, self.ky, self.kth = kx, ky, kth
        self.n = 0

    def __call__(self, x_e, y_e, th_e, v_r, w_r):
        self.n += 1
        fault("law", self.n)
        out = (v_r * math.cos(th_e) + self.kx * x_e,
               w_r + v_r * (self.ky * y_e + self.kth * math.sin(th_e)))
        return RET("law", self.n, out)


class Ctl(Controller):
    signals = ("seen",)

    def __init__(self, gain, armed=True):
        fault("Ctl.__init__", 1)
        self.gain, self.armed = gain, armed
        self.n = dict.fromkeys(("bind", "reset", "compute", "applied", "record"), 0)

    def _count(self, name):
        self.n[name] += 1
        if self.armed:
            fault("ctl.reset" if name == "reset" else name, self.n[name])
        return self.n[name]

    def bind(self, arrays):
        self._count("bind")
        self.seen = arrays["seen"]

    def reset(self, m):
        self._count("reset")

    def compute(self, m):
        n = self._count("compute")
        tau = (-self.gain * (m.v - m.v_ref), -self.gain * (m.omega - m.omega_ref))
        return RET("compute", n, tau)

    def applied(self, tau_r, tau_l):
        self._count("applied")

    def record(self, j):
        self._count("record")
        self.seen[j] = 1.0

    def metadata(self):
        fault("metadata", 1)
        return {{"name": "Ctl"}}
"""

# The plug-in each fault place belongs to: (seam, class).
PLUGIN_OF = {
    "import": ("observer.kind", "Obs"),
    "Obs.__init__": ("observer.kind", "Obs"),
    "obs.reset": ("observer.kind", "Obs"),
    "obs.estimate": ("observer.kind", "Obs"),
    "plain.estimate": ("observer.kind", "Plain"),
    "plain.update": ("observer.kind", "Plain"),
    "law": ("controller.law", "Law"),
    "Ctl.__init__": ("controller.kind", "Ctl"),
    "bind": ("controller.kind", "Ctl"),
    "ctl.reset": ("controller.kind", "Ctl"),
    "compute": ("controller.kind", "Ctl"),
    "applied": ("controller.kind", "Ctl"),
    "record": ("controller.kind", "Ctl"),
    "metadata": ("controller.kind", "Ctl"),
}
PLACES = list(PLUGIN_OF)

EXITS = {  # how a plug-in exits -> how the line says it
    "exit0": ("sys.exit(0)", "sys.exit(0)"),
    "exit3": ("sys.exit(3)", "sys.exit(3)"),
    "exit-msg": ('sys.exit("bye now")', "sys.exit('bye now')"),
    "exit-none": ("sys.exit()", "sys.exit()"),
    "raise-SystemExit": ("raise SystemExit(3)", "sys.exit(3)"),
}


def _toml(seam: str, spec: str) -> str:
    """A 0.05 s scenario (50 control steps of 1 ms) naming ``spec`` at ``seam``; the module is
    in ``plugins`` beside the TOML."""
    head = 'name = "hostile"\nduration = 0.05\nplugin_path = ["plugins"]\n'
    dist = (
        '[[disturbance]]\nkind = "sinusoid"\nchannel = "v"\namplitude = 0.5\nfrequency_hz = 2.0\n'
    )
    gains = "kp = [5.76, 1.8]\nkd = [10.08, 4.2]\n"
    if seam == "observer.kind":
        return (
            f'{head}mode = "velocity"\n[reference]\nv = 1.0\nomega = 0.5\n'
            f'[controller]\n{gains}[observer]\nkind = "{spec}"\n{dist}'
        )
    if seam == "controller.law":
        return (
            f'{head}mode = "trajectory"\n[reference]\nv = 1.0\nomega = 0.5\n'
            f"[initial]\nv = 1.0\nomega = 0.5\npose_error = [0.5, 0.2, 0.1]\n"
            f'[controller]\n{gains}law = "{spec}"\n'
            f"[controller.params]\nkx = 1.0\nky = 2.0\nkth = 1.5\n{dist}"
        )
    return (
        f'{head}mode = "velocity"\n[reference]\nv = 1.0\nomega = 0.5\n'
        f'[controller]\nkind = "{spec}"\n[controller.params]\ngain = 2.0\n{dist}'
    )


def write(
    root: Path,
    seam: str,
    cls: str,
    *,
    where: str = "",
    fault: str = "pass",
    return_at: str = "",
    ret: str = "value",
) -> tuple[Path, str]:
    """``root/s.toml`` naming class ``cls`` of a fresh module at ``seam`` (the module in
    ``root/plugins``), the module faulting with ``fault`` at ``where`` or returning ``ret`` at
    ``return_at``; returns (the TOML's path, the module's name)."""
    mod = f"hostile_plug_{next(_SEQ)}_{os.getpid()}"
    (root / "plugins").mkdir(parents=True)
    src = SOURCE.format(where=where, at=AT, return_at=return_at, fault=fault, ret=ret)
    (root / "plugins" / f"{mod}.py").write_text(src)
    toml = root / "s.toml"
    toml.write_text(_toml(seam, f"{mod}:{cls}"))
    return toml, mod


def _case(root: Path, place: str, fault: str) -> tuple[Path, str]:
    return write(root, *PLUGIN_OF[place], where=place, fault=fault)


def expected(place: str, mod: str, exc_type: str, says: str) -> str:
    """The error line (less ``wmr: error: ``) of a plug-in that raised ``exc_type`` saying
    ``says`` at ``place``. The step: 0 for bind and reset (called once, before the first
    step); AT for estimate, the law, compute, applied and record (called from step 0 on, once
    a step: call AT + 1 is at step AT); AT + 1 for update (called from step 1 on, with the
    torque of the step before); none for the import, the constructor and metadata (read when
    the trace is made). Obs's faults inside its estimate() or update() are the step() the
    loop called (wmr.api.Observer.step)."""
    seam, cls = PLUGIN_OF[place]
    plug = f"{seam}: '{mod}:{cls}'"
    ctl = "controller: 'Ctl'"
    at, first = f"at step {AT} ({T_AT})", "at step 0 (t = 0 s)"
    return {
        "import": f"{plug}: importing '{mod}' raised {exc_type}: {says}",
        # m: the nominal robot's m_v [kg] (the v channel's observer is built first)
        "Obs.__init__": f"{plug} (v channel) rejects its params {{'m': 9.0, 'dt': 0.001}}: "
        f"{exc_type}: {says}",
        "obs.reset": f"{plug} (v channel): reset() raised {exc_type}: {says} {first}",
        "obs.estimate": f"{plug} (v channel): step() raised {exc_type}: {says} {at}",
        "plain.estimate": f"{plug} (v channel): estimate() raised {exc_type}: {says} {at}",
        "plain.update": f"{plug} (v channel): update() raised {exc_type}: {says} at step "
        f"{AT + 1} (t = 0.004 s)",
        "law": f"{plug}: __call__() raised {exc_type}: {says} {at}",
        "Ctl.__init__": f"{plug} rejects its params {{'gain': 2.0}}: {exc_type}: {says}",
        "bind": f"{ctl} raised {exc_type} {first}: {says}",
        "ctl.reset": f"{ctl} raised {exc_type} {first}: {says}",
        "compute": f"{ctl} raised {exc_type} {at}: {says}",
        "applied": f"{ctl} raised {exc_type} {at}: {says}",
        "record": f"{ctl} raised {exc_type} {at}: {says}",
        "metadata": f"{ctl}.metadata() must return a JSON-serializable dict of finite values: "
        f"{says}",
    }[place]


def _run(capsys, toml: Path, out: Path, *extra) -> tuple[int, str, str]:
    return _cli(capsys, "run", toml, "--out", out, "--no-figures", *extra)


def _files(d: Path) -> dict[str, str | None]:
    """:func:`test_hostile._tree` of ``d`` less the plug-in's bytecode cache (written by its
    import unless PYTHONDONTWRITEBYTECODE is set)."""
    return {k: v for k, v in _tree(d).items() if "__pycache__" not in k}


def _causes(exc: BaseException) -> list[type]:
    """The types of ``exc``'s chain of causes (``raise ... from``), the first one first."""
    out = []
    while exc.__cause__ is not None:
        exc = exc.__cause__
        out.append(type(exc))
    return out


@pytest.fixture
def plant_inputs(monkeypatch):
    """Every actuator input either plant receives in the test (all must be finite)."""
    from wmr.plants.ideal import IdealPlant
    from wmr.plants.mujoco import MujocoPlant

    sent: list[tuple[float, float]] = []
    for cls in (IdealPlant, MujocoPlant):

        def step(self, u_r, u_l, _orig=cls.step):
            sent.append((u_r, u_l))
            return _orig(self, u_r, u_l)

        monkeypatch.setattr(cls, "step", step)
    yield sent
    assert all(math.isfinite(u) for pair in sent for u in pair), "a non-finite plant input"


# --- case 1: sys.exit() in a plug-in ------------------------------------------------------------


@pytest.mark.parametrize("how", list(EXITS))
@pytest.mark.parametrize("place", PLACES)
def test_sys_exit_in_a_plugin_is_a_one_line_plugin_error(tmp_path, capsys, place, how):
    """Wherever the plug-in exits, with whatever code: exit 2 (never the plug-in's 0 or 3),
    the one line naming the plug-in and the step, nothing on stdout, nothing written."""
    fault, says = EXITS[how]
    toml, mod = _case(tmp_path / "case", place, fault)
    parent = tmp_path / "results"
    parent.mkdir()
    rc, out, err = _run(capsys, toml, parent / "run")
    assert rc == EXIT_BAD_INPUT
    assert err == f"wmr: error: {expected(place, mod, 'SystemExit', says)}\n"
    assert out == ""
    assert list(parent.iterdir()) == []


@pytest.mark.parametrize("place", PLACES)
def test_an_exiting_plugin_leaves_the_disk_as_a_raising_one_does(tmp_path, capsys, place):
    """With --force over a previous result: the plug-in that exits and the one that raises a
    RuntimeError at the same place both leave that result as it was and nothing beside it (no
    partial directory); their lines differ only in what was raised."""
    for fault, exc_type, says in (
        ('raise RuntimeError("boom")', "RuntimeError", "boom"),
        ("sys.exit(3)", "SystemExit", "sys.exit(3)"),
    ):
        d = tmp_path / exc_type
        toml, mod = _case(d, place, fault)
        _previous(d)
        before = _files(d)
        rc, out, err = _run(capsys, toml, d / "out", "--force")
        assert rc == EXIT_BAD_INPUT
        _assert_one_line(err)
        assert err == f"wmr: error: {expected(place, mod, exc_type, says)}\n"
        assert _files(d) == before


@pytest.mark.parametrize("command", ["compare", "render"])
def test_the_other_commands_that_run_a_scenario_say_the_same(tmp_path, capsys, command):
    """``wmr compare`` (both plants) and ``wmr render`` (a filmed run): the same line, exit 2,
    no output directory, no partial video."""
    toml, mod = _case(tmp_path / "case", "compute", "sys.exit(0)")
    parent = tmp_path / "results"
    parent.mkdir()
    extra = ["--duration", "0.05"] if command == "render" else []
    rc, out, err = _cli(capsys, command, toml, "--out", parent / "x", *extra)
    assert (rc, err) == (
        EXIT_BAD_INPUT,
        f"wmr: error: {expected('compute', mod, 'SystemExit', 'sys.exit(0)')}\n",
    )
    assert list(parent.iterdir()) == []


def test_an_exit_at_import_is_reported_again_on_the_next_run(tmp_path, capsys):
    """A module whose import exited is not left half-imported: the next run imports it again
    and says the same; sys.path is as it was."""
    toml, mod = _case(tmp_path, "import", "sys.exit(0)")
    path = list(sys.path)
    line = f"wmr: error: {expected('import', mod, 'SystemExit', 'sys.exit(0)')}\n"
    for i in range(2):
        assert _run(capsys, toml, tmp_path / f"out{i}")[::2] == (EXIT_BAD_INPUT, line)
    assert mod not in sys.modules and sys.path == path


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_through_the_loop_api_it_is_a_plugin_error_before_a_bad_step(tmp_path, plant, plant_inputs):
    """wmr.loop.run: a PluginError with the same words, caused by the SystemExit; the plant
    took the AT good steps before the exit at step AT and no other."""
    for place in ("obs.estimate", "plain.estimate", "law", "compute"):
        toml, mod = _case(tmp_path / place, place, "sys.exit(0)")
        plant_inputs.clear()
        with pytest.raises(PluginError) as info:
            loop.run(S.load(toml), plant)
        assert str(info.value) == expected(place, mod, "SystemExit", "sys.exit(0)")
        assert _causes(info.value)[-1:] == [SystemExit]
        assert len(plant_inputs) == AT


def test_ctrl_c_in_a_plugin_still_interrupts_the_command(tmp_path, capsys):
    """A SIGINT that arrives while the plug-in runs (it signals itself) is the command's
    interruption (wmr.outputs.interrupts), not a plug-in error: exit 130, its line, nothing
    written."""
    toml, _ = _case(tmp_path / "case", "obs.estimate", "os.kill(os.getpid(), signal.SIGINT)")
    parent = tmp_path / "results"
    parent.mkdir()
    rc, out, err = _run(capsys, toml, parent / "run")
    assert rc == EXIT_INTERRUPTED == 128 + signal.SIGINT
    assert err == "wmr: interrupted by SIGINT; nothing written\n"
    assert list(parent.iterdir()) == []


def test_a_keyboardinterrupt_raised_in_a_plugin_is_the_commands_interruption(tmp_path, capsys):
    toml, _ = _case(tmp_path / "case", "compute", "raise KeyboardInterrupt")
    parent = tmp_path / "results"
    parent.mkdir()
    rc, out, err = _run(capsys, toml, parent / "run")
    assert (rc, err) == (EXIT_INTERRUPTED, "wmr: interrupted; nothing written\n")
    assert list(parent.iterdir()) == []


@pytest.mark.parametrize("exc", ["KeyboardInterrupt", "GeneratorExit"])
@pytest.mark.parametrize("place", ["import", "Ctl.__init__", "obs.estimate", "compute"])
def test_keyboardinterrupt_and_generatorexit_pass_through_unchanged(tmp_path, exc, place):
    """FAULTS is Exception and SystemExit, nothing more: KeyboardInterrupt must reach the
    interrupt handling, GeneratorExit is the generators' closing protocol
    (wmr.control.plugin_values.FAULTS says why); the loop API lets both through as they were
    raised."""
    assert FAULTS == (Exception, SystemExit)  # noqa: SIM300  (the value under test first)
    toml, _ = _case(tmp_path, place, f"raise {exc}('by hand')")
    with pytest.raises(BaseException) as info:
        loop.run(S.load(toml), "ideal")
    assert type(info.value).__name__ == exc and str(info.value) == "by hand"


def _armed_and_not(root: Path) -> tuple[S.Scenario, S.Scenario, str]:
    """Two scenarios of one batch structure with the controller plug-in that exits in
    compute(): armed, and disarmed (``armed = false``: it never exits); and the armed one's
    line."""
    toml, mod = _case(root, "compute", "sys.exit(0)")
    quiet = root / "quiet.toml"
    quiet.write_text(toml.read_text().replace("gain = 2.0\n", "gain = 2.0\narmed = false\n"))
    return S.load(toml), S.load(quiet), expected("compute", mod, "SystemExit", "sys.exit(0)")


def test_the_batch_fails_the_exiting_run_and_runs_the_others(tmp_path):
    """wmr.batch (a plug-in's batch runs each run through the single loop,
    wmr.batch.fallback): the run whose plug-in exits is a failed row with the line and no
    metrics; the next run completes."""
    bad, good, line = _armed_and_not(tmp_path)
    assert run_one(bad, "ideal", True) == ("failed", line, {}, None)
    res = batch.run([bad, good], "ideal", progress=False)
    assert list(res.status) == ["failed", "completed"]
    assert list(res.error) == [line, None]
    assert res.metrics[0] == {} and res.metrics[1]


def test_a_sweep_worker_fails_the_rows_of_an_exiting_plugin(tmp_path):
    """The sweep's worker function (as a pool or Dask worker runs it, here in-process): the
    row is failed with the line, the other completes; the task returns (a SystemExit would
    have ended it, and with it the sweep)."""
    bad, good, line = _armed_and_not(tmp_path)
    out = run_batch(Task(0, (0, 1), (bad, good), "ideal"))
    assert (out.status, out.error) == (["failed", "completed"], [line, None])
    toml, mod = _case(tmp_path / "import", "import", "sys.exit(3)")
    out = run_batch(Task(1, (2,), (S.load(toml),), "ideal"))
    assert (out.status, out.error) == (
        ["failed"],
        [expected("import", mod, "SystemExit", "sys.exit(3)")],
    )


@pytest.mark.parametrize("workers", ["1", "2"])  # this process; a pool of worker processes
def test_wmr_sweep_of_an_exiting_plugin_is_its_rows_failed_as_for_a_raising_one(
    tmp_path, capsys, workers
):
    """``wmr sweep`` of a controller plug-in that exits (at import or at step AT) or raises a
    RuntimeError there: the same outcome, the sweep's results written with every row failed
    with its line, exit 0 (a failed run is a row, not the sweep's end); before, the exit
    ended the sweep (a SystemExit out of wmr.cli.main, from this process or re-raised from
    the pool worker's future)."""
    import pyarrow.parquet as pq

    cases = [("compute", "sys.exit(3)", "SystemExit", "sys.exit(3)")]
    if workers == "1":
        cases += [
            ("compute", 'raise RuntimeError("boom")', "RuntimeError", "boom"),
            ("import", "sys.exit(0)", "SystemExit", "sys.exit(0)"),
        ]
    for i, (where, fault, exc_type, says) in enumerate(cases):
        d = tmp_path / str(i)
        toml, mod = write(d, "controller.kind", "Ctl", where=where, fault=fault)
        if where == "import":
            line = f"controller.kind: '{mod}:Ctl': importing '{mod}' raised {exc_type}: {says}"
        else:
            line = expected(where, mod, exc_type, says)
        rc, out, err = _cli(
            capsys, "sweep", toml, "--grid", "controller.params.gain=1,2", "--workers", workers,
            "--out", d / "out", "--no-figures",
        )  # fmt: skip
        assert (rc, err) == (0, "")
        assert sorted(p.name for p in (d / "out").iterdir()) == [
            "results.csv",
            "results.parquet",
            "sweep.toml",
        ]
        rows = pq.read_table(d / "out" / "results.parquet").select(["status", "error"])
        assert rows.to_pylist() == [{"status": "failed", "error": line}] * 2


def test_an_escaped_system_exit_fails_the_batch_not_the_sweep(monkeypatch):
    """The worker's last line: a SystemExit out of wmr.batch.run (none of wmr's own raises
    one) fails the batch's rows, said as the exit it was."""
    from wmr.sweep import worker

    class Exits:
        @staticmethod
        def run(*args, **kwargs):
            raise SystemExit(3)

    monkeypatch.setattr(worker, "batching", lambda: Exits)
    out = run_batch(Task(7, (4, 5), (None, None), "ideal"))
    assert (out.status, out.error) == (["failed"] * 2, ["SystemExit: sys.exit(3)"] * 2)


@pytest.mark.parametrize("face", ["gymnasium", "dm_env"])
@pytest.mark.parametrize("place", ["import", "ctl.reset", "metadata", "compute", "applied"])
def test_the_environments_raise_the_plugin_error(tmp_path, face, place):
    """In residual mode the scenario's plug-in controller runs under the agent: its exit is a
    PluginError raised to the agent's code, from reset() (import, reset, metadata) or from
    the step() whose base torques it computes (compute, step AT) or that applied them
    (applied, step AT), with the loop's words."""
    pytest.importorskip(face)
    if place == "import":
        toml, mod = write(tmp_path, "controller.kind", "Ctl", where="import", fault="sys.exit(0)")
        line = f"controller.kind: '{mod}:Ctl': importing '{mod}' raised SystemExit: sys.exit(0)"
    else:
        toml, mod = _case(tmp_path, place, "sys.exit(0)")
        line = expected(place, mod, "SystemExit", "sys.exit(0)")
    if face == "gymnasium":
        from wmr.envs import WmrEnv as Env
    else:
        from wmr.envs.dm import WmrDmEnv as Env
    env = Env(S.load(toml), "ideal", action="residual")
    steps = 0
    with pytest.raises(PluginError) as info:
        env.reset()
        for steps in range(1, 2 * AT):  # noqa: B007  (the count is asserted)
            env.step(np.zeros(2))
    assert str(info.value) == line
    # the import's and metadata's errors are raised from None, as for any exception there
    assert _causes(info.value)[-1:] == ([] if place in ("import", "metadata") else [SystemExit])
    # the step() of step AT, the (AT + 1)th, raised; reset() before any
    assert steps == (0 if place in ("import", "ctl.reset", "metadata") else AT + 1)
    env.close()


# --- case 10: returns read as numbers that are none ---------------------------------------------

NOT_NUMBERS = [  # source of the return; its repr is what the line quotes
    "'0.25'",
    "b'0.25'",
    "True",
    "False",
    "None",
    "0.25j",
    "np.str_('0.25')",
    "np.bytes_(b'0.25')",
    "np.bool_(True)",
    "np.complex128(0.25)",
    "np.array(0.25)",
    "np.array([0.25])",
    "[0.25]",
    "Decimal('0.25')",
]


def _shown(src: str) -> str:
    from decimal import Decimal

    return repr(eval(src, {"np": np, "Decimal": Decimal}))


@pytest.mark.parametrize("cls,method", [("Obs", "step"), ("Plain", "estimate")])
@pytest.mark.parametrize("ret", NOT_NUMBERS)
def test_an_observer_returning_no_number_is_refused(tmp_path, capsys, ret, cls, method):
    """Case 10: an estimate of '0.25' was taken as 0.25; now it and every other non-number is
    refused as the controller seam refuses a string: exit 2, the line naming the plug-in, the
    method the loop called and the step, nothing written."""
    toml, mod = write(tmp_path / "case", "observer.kind", cls, return_at="estimate", ret=ret)
    if ret.startswith("Decimal"):
        src = next((tmp_path / "case" / "plugins").glob("*.py"))
        src.write_text("from decimal import Decimal\n" + src.read_text())
    parent = tmp_path / "results"
    parent.mkdir()
    rc, out, err = _run(capsys, toml, parent / "run")
    assert rc == EXIT_BAD_INPUT
    assert err == (
        f"wmr: error: observer.kind: '{mod}:{cls}' (v channel): {method}() returned "
        f"{_shown(ret)}; expected a number at step {AT} ({T_AT})\n"
    )
    assert list(parent.iterdir()) == []


def test_an_integer_beyond_the_float_range_is_refused_abbreviated(tmp_path, capsys):
    toml, mod = write(tmp_path, "observer.kind", "Plain", return_at="estimate", ret="10**400")
    rc, out, err = _run(capsys, toml, tmp_path / "run")
    assert (rc, err) == (
        EXIT_BAD_INPUT,
        f"wmr: error: observer.kind: '{mod}:Plain' (v channel): estimate() returned "
        f"100000...000 (401 digits); expected a number at step {AT} ({T_AT})\n",
    )


LAW_NOT_NUMBERS = [
    "('0.25', 0.5)",
    "(0.25, True)",
    "(0.25, 0.5j)",
    "np.array(['0.25', '0.5'])",
    "(np.bool_(True), 0.5)",
    "'ab'",
    "b'ab'",
    "{0.25: 0.5, 1.0: 2.0}",
    "{0.25, 0.5}",
    "(0.25, 0.5, 1.0)",
    "(0.25,)",
    "None",
    "0.25",
]


@pytest.mark.parametrize("ret", LAW_NOT_NUMBERS)
def test_a_law_returning_no_pair_of_numbers_is_refused(tmp_path, capsys, ret):
    toml, mod = write(tmp_path / "case", "controller.law", "Law", return_at="law", ret=ret)
    rc, out, err = _run(capsys, toml, tmp_path / "run")
    assert rc == EXIT_BAD_INPUT
    assert err == (
        f"wmr: error: controller.law: '{mod}:Law': __call__() returned {_shown(ret)}; expected "
        f"2 numbers at step {AT} ({T_AT})\n"
    )
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("ret", ["b'\\x01\\x02'", "{1.0: 2.0, 3.0: 4.0}", "{1.0, 2.0}"])
def test_a_controller_returning_bytes_a_mapping_or_a_set_is_refused(tmp_path, capsys, ret):
    """Two bytes unpacked into two ints (1, 2) that were taken as torques [N m], a dict into
    its keys, a set into its items in hash order; no more."""
    toml, mod = write(tmp_path / "case", "controller.kind", "Ctl", return_at="compute", ret=ret)
    rc, out, err = _run(capsys, toml, tmp_path / "run")
    assert (rc, err) == (
        EXIT_BAD_INPUT,
        f"wmr: error: controller: 'Ctl' returned {_shown(ret)} at step {AT} ({T_AT}); "
        f"expected two numbers (tau_r, tau_l) [N m]\n",
    )
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "ret", ["0", "np.float32(0.0)", "np.int64(0)", "np.float64(0.0)", "Fraction(0)", "-0.0"]
)
def test_real_numbers_of_any_type_are_numbers_and_change_nothing(tmp_path, ret):
    """An estimate of 0 as an int, a numpy float32, int64 or float64, a Fraction, -0.0: the
    run is that of the float 0.0, bit for bit (each converts to the float +-0.0 exactly, and
    the controller's arithmetic is the same for both zeros)."""
    ref_toml, _ = write(tmp_path / "ref", "observer.kind", "Plain")
    toml, _ = write(tmp_path / "case", "observer.kind", "Plain", return_at="estimate", ret=ret)
    assert loop.run(S.load(toml), "ideal").equal(loop.run(S.load(ref_toml), "ideal"))


class _Echo:
    """A plug-in returning ``out`` from each method."""

    def __init__(self, out):
        self.out = out

    def estimate(self, de):
        return self.out

    def __call__(self, *args):
        return self.out


def _estimate(out):  # as the observer seam checks it
    n = RETURNS["observer.kind"]["estimate"]
    return Checked(_Echo(out), {"estimate": n}, "o").estimate(0.0)


def _law(out):  # as the tracking-law seam checks it
    n = RETURNS["controller.law"]["__call__"]
    return Checked(_Echo(out), {"__call__": n}, "l")(0.0)


BAD = ["0.25", b"1", True, np.bool_(False), None, 1j, np.str_("1"), np.array(1.0), np.int8]
GOOD = [(3, 3.0), (np.float32(0.5), 0.5), (np.int8(-2), -2.0), (Fraction(1, 4), 0.25)]


@pytest.mark.parametrize("bad", BAD, ids=repr)
def test_one_validator_refuses_for_every_seam(bad):
    """wmr.control.plugin_values.real is the test of a number for the controller's torques, an
    observer's estimate and a law's commands: what it refuses, all three refuse."""
    with pytest.raises(TypeError):
        real(bad)
    with pytest.raises(PluginError, match="expected a number$"):
        _estimate(bad)
    with pytest.raises(PluginError, match="expected 2 numbers$"):
        _law((bad, 0.0))
    with pytest.raises(PluginError, match=r"expected two numbers \(tau_r, tau_l\) \[N m\]$"):
        checked_torques((0.0, bad), "'c'", 0, 1e-3)


@pytest.mark.parametrize("good,value", GOOD, ids=repr)
def test_one_validator_accepts_for_every_seam(good, value):
    got = (real(good), _estimate(good), *_law((good, good)))
    got += checked_torques((good, good), "'c'", 0, 1e-3)
    assert got == (value,) * 6 and all(type(x) is float for x in got)


def test_an_endless_or_enormous_return_is_refused_at_once():
    """An endless iterator is refused after n + 1 items (not read forever); an integer too
    long to print is named by its type; a long return is cut to 100 characters."""
    assert numbers(iter([1, 2]), 2) == (1.0, 2.0)
    assert numbers(iter([1, 2, 3]), 3) == (1.0, 2.0, 3.0)
    for n in (2, 3):
        with pytest.raises(ValueError):
            numbers(itertools.count(), n)
    with pytest.raises(PluginError) as info:
        checked_torques((10**5000, 0.0), "'c'", 1, 1e-3)
    assert str(info.value) == (
        "controller: 'c' returned a tuple at step 1 (t = 0.001 s); expected two numbers "
        "(tau_r, tau_l) [N m]"
    )
    with pytest.raises(PluginError) as info:
        checked_torques(list(range(10**5)), "'c'", 1, 1e-3)
    assert str(info.value) == (
        f"controller: 'c' returned {repr(list(range(10**5)))[:97]}... at step 1 "
        "(t = 0.001 s); expected two numbers (tau_r, tau_l) [N m]"
    )


@pytest.mark.parametrize(
    "code,says",
    [
        (None, "sys.exit()"),
        (0, "sys.exit(0)"),
        (3, "sys.exit(3)"),
        ("bye", "sys.exit('bye')"),
        ("x" * 200, f"sys.exit('{'x' * 96}...)"),  # the code's repr cut to 100 characters
        (10**5000, "sys.exit(an integer of about 5001 digits)"),  # no repr (> 4300 digits)
    ],
    ids=["none", "0", "3", "str", "long-str", "huge-int"],
)
def test_the_line_says_the_exit_as_the_call_that_raised_it(code, says):
    """str(SystemExit(3)) is a bare "3" (nothing for sys.exit()): the line quotes the call."""
    assert what(SystemExit(code)) == says
    assert what(ValueError("as str()")) == "as str()"


@pytest.mark.parametrize(
    "ret,says",
    [
        ("('0.25', 0.0)", "returned ('0.25', 0.0) {at}; expected two numbers (tau_r, tau_l) [N m]"),
        ("b'ab'", "returned b'ab' {at}; expected two numbers (tau_r, tau_l) [N m]"),
        ("(math.nan, 0.0)", "returned a non-finite torque (nan, 0.0) {at}"),
    ],
)
def test_the_residuals_plugin_base_is_held_to_the_loops_check(tmp_path, ret, says):
    """In residual mode the base plug-in controller's torques are checked as wmr.loop.run
    checks them (before, '0.25' was a bare TypeError in step() and NaN a terminated
    episode): a PluginError from the step() of step AT, the loop's words."""
    pytest.importorskip("gymnasium")
    from wmr.envs import WmrEnv

    toml, _ = write(tmp_path, "controller.kind", "Ctl", return_at="compute", ret=ret)
    sc = S.load(toml)
    with pytest.raises(PluginError) as info:
        loop.run(sc, "ideal")
    line = f"controller: 'Ctl' {says.format(at=f'at step {AT} ({T_AT})')}"
    assert str(info.value) == line
    env = WmrEnv(sc, "ideal", action="residual")
    env.reset()
    for _ in range(AT):
        env.step(np.zeros(2))
    with pytest.raises(PluginError) as info:
        env.step(np.zeros(2))
    assert str(info.value) == line
    env.close()
