"""User plug-ins through a scenario TOML (issue 8): good ones run on both plants and reproduce
the built-ins they re-implement bit for bit; every bad one is a one-line ``wmr: error:`` naming
it (and, during a run, the step), exit status 2, nothing written, and no non-finite input ever
reaches a plant.

Each test writes its plug-in module ``userplug.py`` into its own directory: the same module
name in another directory, or edited, must be the one imported (never a cached other file).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from wmr import cli, loop, presets
from wmr import scenario as S
from wmr.errors import PluginError
from wmr.plants.ideal import IdealPlant
from wmr.plants.mujoco import MujocoPlant
from wmr.plugins import load_object
from wmr.trace import LOOP_SIGNALS

PLANTS = ("ideal", "mujoco")
FAIL_AT = 3  # the control step at which the misbehaving plug-ins misbehave

HEADER = """\
import math
from wmr.api import Controller, Observer, TrackingLaw
"""

# Good plug-ins, one per seam; each re-implements a built-in with the same arithmetic.
GOOD = {
    # observer.kind = "none": delta_hat = 0
    "observer.kind": """
class Obs(Observer):
    def __init__(self, m, dt, gain=1.0):
        super().__init__(m, dt)
        if not gain > 0:
            raise ValueError(f"gain must be > 0, got {gain}")
        self.calls = 0
    def reset(self, de0):
        pass
    def estimate(self, de):
        self.calls += 1
        return BAD(self.calls, 0.0)
    def update(self, tau, de):
        pass
""",
    # controller.law = "kanayama" with rho = (Kx, Ky, Kth)
    "controller.law": """
class Law(TrackingLaw):
    def __init__(self, kx, ky, kth, gain=1.0):
        if not gain > 0:
            raise ValueError(f"gain must be > 0, got {gain}")
        self.kx, self.ky, self.kth = kx, ky, kth
        self.calls = 0
    def __call__(self, x_e, y_e, th_e, v_r, w_r):
        self.calls += 1
        out = (v_r * math.cos(th_e) + self.kx * x_e,
               w_r + v_r * (self.ky * y_e + self.kth * math.sin(th_e)))
        return BAD(self.calls, out)
""",
    # controller.kind = eq. 22 without an observer: PaperController with observer.kind = "none"
    "controller.kind": """
class Ctl(Controller):
    def __init__(self, kp, kd, gain=1.0):
        if not gain > 0:
            raise ValueError(f"gain must be > 0, got {gain}")
        self.kp, self.kd = kp, kd
    def reset(self, m):
        self.e_v = self.e_w = 0.0
        self.de_v = self.de_w = None
        self.calls = 0
    def compute(self, m):
        self.calls += 1
        de_v, de_w = m.v - m.v_d, m.omega - m.omega_d
        if self.de_v is not None:  # the trapezoidal integral of e', as the paper's loop
            self.e_v += 0.5 * m.dt * (self.de_v + de_v)
            self.e_w += 0.5 * m.dt * (self.de_w + de_w)
        self.de_v, self.de_w = de_v, de_w
        tau_v = 0.0 - (self.kp[0] * self.e_v + self.kd[0] * de_v)
        tau_w = 0.0 - (self.kp[1] * self.e_w + self.kd[1] * de_w)
        half_r, inv_R = 0.5 * m.robot.r, 1.0 / m.robot.R
        out = half_r * (tau_v + tau_w * inv_R), half_r * (tau_v - tau_w * inv_R)
        return BAD(self.calls, out)
""",
}
CLASS = {"observer.kind": "Obs", "controller.law": "Law", "controller.kind": "Ctl"}
KP, KD = [5.76, 1.8], [10.08, 4.2]
RHO = [1.0, 2.0, 1.5]

# How a plug-in misbehaves at call FAIL_AT + 1 (control step FAIL_AT): BAD(calls, out).
MISBEHAVE = {
    "ok": "def BAD(calls, out):\n    return out\n",
    "nan": f"def BAD(calls, out):\n    return math.nan if calls > {FAIL_AT} and "
    f"isinstance(out, float) else ((math.nan, 0.0) if calls > {FAIL_AT} else out)\n",
    "shape": f"def BAD(calls, out):\n    return (1.0, 2.0, 3.0) if calls > {FAIL_AT} else out\n",
    "raises": f"def BAD(calls, out):\n    return 1.0 / 0.0 if calls > {FAIL_AT} else out\n",
}


def _scenario_toml(seam: str, spec: str, params: dict) -> str:
    """A 0.05 s scenario (50 control steps) that names ``spec`` at ``seam``, with the plug-in
    module in the directory ``plugins`` beside it (``plugin_path``)."""
    table = "\n".join(f"{k} = {v!r}" for k, v in params.items())
    common = 'duration = 0.05\nplugin_path = ["plugins"]\n'
    dist = (
        '[[disturbance]]\nkind = "sinusoid"\nchannel = "v"\namplitude = 0.5\nfrequency_hz = 2.0\n'
    )
    if seam == "observer.kind":
        return (
            f'name = "plug"\nmode = "velocity"\n{common}[reference]\nv = 1.0\nomega = 0.5\n'
            f'[controller]\nkp = {KP}\nkd = {KD}\n[observer]\nkind = "{spec}"\n'
            f"[observer.params]\n{table}\n{dist}"
        )
    if seam == "controller.law":
        return (
            f'name = "plug"\nmode = "trajectory"\n{common}[reference]\nv = 1.0\n'
            f"omega = 0.5\n[initial]\nv = 1.0\nomega = 0.5\npose_error = [0.5, 0.2, 0.1]\n"
            f'[controller]\nkp = {KP}\nkd = {KD}\nlaw = "{spec}"\n[controller.params]\n'
            f"{table}\n{dist}"
        )
    return (
        f'name = "plug"\nmode = "velocity"\n{common}[reference]\nv = 1.0\nomega = 0.5\n'
        f'[controller]\nkind = "{spec}"\n[controller.params]\n{table}\n{dist}'
    )


def _params(seam: str, **extra) -> dict:
    base = {
        "observer.kind": {},
        "controller.law": dict(zip(("kx", "ky", "kth"), RHO, strict=True)),
        "controller.kind": {"kp": KP, "kd": KD},
    }[seam]
    return {**base, **extra}


def write_case(
    root: Path,
    seam: str,
    *,
    spec: str | None = None,
    source: str | None = None,
    misbehave: str = "ok",
    params: dict | None = None,
) -> Path:
    """``root/s.toml`` naming ``spec`` (default ``userplug:<Class>``), and
    ``root/plugins/userplug.py``; returns the TOML's path."""
    (root / "plugins").mkdir(parents=True)
    body = GOOD[seam] if source is None else source
    (root / "plugins" / "userplug.py").write_text(HEADER + MISBEHAVE[misbehave] + body)
    spec = f"userplug:{CLASS[seam]}" if spec is None else spec
    toml = root / "s.toml"
    toml.write_text(_scenario_toml(seam, spec, _params(seam) if params is None else params))
    return toml


@pytest.fixture(autouse=True)
def plant_inputs(monkeypatch):
    """Every actuator input either plant receives in this test; all must be finite."""
    sent: list[tuple[float, float]] = []
    for cls in (IdealPlant, MujocoPlant):

        def step(self, u_r, u_l, _orig=cls.step):
            sent.append((u_r, u_l))
            return _orig(self, u_r, u_l)

        monkeypatch.setattr(cls, "step", step)
    yield sent
    assert all(math.isfinite(u) for pair in sent for u in pair), "a non-finite plant input"


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


# --- good plug-ins --------------------------------------------------------------------------


def _builtin_twin(seam: str, sc: S.Scenario) -> S.Scenario:
    """The scenario with the built-in the GOOD plug-in of ``seam`` re-implements."""
    from dataclasses import replace

    from wmr.params import ControllerParams, Gains, ObserverParams, TrackingParams

    if seam == "observer.kind":
        return replace(sc, observer=ObserverParams(kind="none"))
    if seam == "controller.law":
        return replace(sc, tracking=TrackingParams(rho=tuple(RHO), law="kanayama"))
    return replace(
        sc,
        controller=ControllerParams(),
        gains=Gains(kp=KP, kd=KD),
        observer=ObserverParams(kind="none"),
    )


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("seam", list(GOOD))
def test_user_plugin_from_a_toml_path_reproduces_its_builtin(tmp_path, seam, plant, plant_inputs):
    """A class found through ``plugin_path`` runs on both plants, the trace names it in
    ``meta["controller"]``, and, doing the built-in's arithmetic, gives the built-in's
    wheel torques and states bit for bit."""
    sc = S.load(write_case(tmp_path, seam))
    tr = loop.run(sc, plant)
    twin = loop.run(_builtin_twin(seam, sc), plant)
    meta = tr.meta["controller"]
    if seam == "controller.kind":
        assert meta == {"name": "Ctl"}
    else:
        key = "observer" if seam == "observer.kind" else "law"
        assert meta[key] == f"userplug:{CLASS[seam]}" and meta["name"] == "paper"
    for name in LOOP_SIGNALS:
        assert np.array_equal(tr[name], twin[name]), name
    assert len(tr) == sc.steps + 1 and len(plant_inputs) == 2 * sc.steps


def test_same_module_name_in_another_directory_or_edited_is_imported_anew(tmp_path):
    """Two scenario directories each with their own ``userplug.py``: each scenario gets its
    own class (never the first one imported, cached under the same name); an edited file is
    read again."""
    a = S.load(write_case(tmp_path / "a", "controller.law"))
    src_b = GOOD["controller.law"].replace("self.kx * x_e", "2.0 * self.kx * x_e")
    b = S.load(write_case(tmp_path / "b", "controller.law", source=src_b))
    law_a = load_object(a.tracking.law, "t", a.plugin_path)(1.0, 0.0, 0.0)
    law_b = load_object(b.tracking.law, "t", b.plugin_path)(1.0, 0.0, 0.0)
    assert law_a(1.0, 0.0, 0.0, 0.0, 0.0) == (1.0, 0.0)
    assert law_b(1.0, 0.0, 0.0, 0.0, 0.0) == (2.0, 0.0)
    path = tmp_path / "a" / "plugins" / "userplug.py"
    path.write_text(path.read_text().replace("self.kx * x_e", "3.0 * self.kx * x_e"))
    import os

    st = path.stat()  # a new modification time, whatever the file system's resolution
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    law_a2 = load_object(a.tracking.law, "t", a.plugin_path)(1.0, 0.0, 0.0)
    assert law_a2(1.0, 0.0, 0.0, 0.0, 0.0) == (3.0, 0.0)


def test_a_plugin_named_like_an_imported_module_is_refused(tmp_path):
    """``plugins/json.py`` beside the scenario cannot silently be the standard library's."""
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "json.py").write_text("class Law:\n    pass\n")
    with pytest.raises(PluginError, match=r"controller.law: 'json:Law': .*already imported"):
        load_object("json:Law", "controller.law", [str(tmp_path / "p")])


# --- bad plug-ins ---------------------------------------------------------------------------

WRONG_SIGNATURE = {
    "observer.kind": GOOD["observer.kind"].replace(
        "def estimate(self, de):", "def estimate(self):"
    ),
    "controller.law": GOOD["controller.law"].replace(
        "def __call__(self, x_e, y_e, th_e, v_r, w_r):", "def __call__(self, x_e, y_e):"
    ),
    "controller.kind": GOOD["controller.kind"].replace(
        "def compute(self, m):", "def compute(self):"
    ),
}

# (case, TOML spec (None: the class), source (None: GOOD), params, what the message says)
BAD_BEFORE_RUN = [
    ("missing module", "nosuchplug:{cls}", None, None, "no module named 'nosuchplug'"),
    ("missing class", "userplug:Nope", None, None, "has no attribute 'Nope'"),
    ("not a class", "userplug:NOT_A_CLASS", "NOT_A_CLASS = 3\n", None, "is a int, not a class"),
    ("wrong signature", None, "WRONG", None, "does not accept"),
    ("rejects its params", None, None, {"gain": -1.0}, "rejects its params"),
    ("unknown param", None, None, {"gian": 1.0}, "unexpected keyword argument 'gian'"),
    ("abstract", None, "ABSTRACT", None, "does not implement"),
    (
        "module raises on import",
        None,
        "raise RuntimeError('broken plug-in')\n",
        None,
        "raised RuntimeError: broken plug-in",
    ),
]
ABSTRACT = {
    "observer.kind": "class Obs(Observer):\n    pass\n",
    "controller.law": "class Law(TrackingLaw):\n    pass\n",
    "controller.kind": "class Ctl(Controller):\n    pass\n",
}


def _bad_case(tmp_path, seam, case):
    name, spec, source, params, says = case
    spec = None if spec is None else spec.format(cls=CLASS[seam])
    if source == "WRONG":
        source = WRONG_SIGNATURE[seam]
    elif source == "ABSTRACT":
        source = ABSTRACT[seam]
    p = None if params is None else _params(seam, **params)
    return write_case(tmp_path / "case", seam, spec=spec, source=source, params=p), says


def _assert_one_line_error(rc, out, err, field, plugin, says, parent: Path):
    assert rc == 2
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"wmr: error: {field}"), lines[0]
    assert plugin in lines[0] and says in lines[0], lines[0]
    assert "Traceback" not in err
    assert list(parent.iterdir()) == [], "something was written"


@pytest.mark.parametrize("case", BAD_BEFORE_RUN, ids=[c[0] for c in BAD_BEFORE_RUN])
@pytest.mark.parametrize("seam", list(GOOD))
def test_bad_plugin_is_one_line_exit_2_nothing_written(tmp_path, capsys, seam, case, plant_inputs):
    toml, says = _bad_case(tmp_path, seam, case)
    parent = tmp_path / "results"
    parent.mkdir()
    rc, out, err = run_cli(capsys, "run", str(toml), "--out", str(parent / "run"))
    plugin = case[1].format(cls=CLASS[seam]) if case[1] else f"userplug:{CLASS[seam]}"
    _assert_one_line_error(rc, out, err, seam, plugin, says, parent)
    assert plant_inputs == []  # refused before the first step


RUNTIME = [
    ("nan", "non-finite"),
    ("shape", "returned (1.0, 2.0, 3.0)"),
    ("raises", "raised ZeroDivisionError"),
]


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("misbehave,says", RUNTIME, ids=[r[0] for r in RUNTIME])
@pytest.mark.parametrize("seam", list(GOOD))
def test_plugin_misbehaving_during_a_run(
    tmp_path, capsys, seam, misbehave, says, plant, plant_inputs
):
    """At step FAIL_AT the plug-in returns NaN, a wrong shape, or raises: one line naming it
    (the class), exit 2, nothing written; the plant took exactly the FAIL_AT good steps."""
    toml = write_case(tmp_path / "case", seam, misbehave=misbehave)
    parent = tmp_path / "results"
    parent.mkdir()
    rc, out, err = run_cli(capsys, "run", str(toml), "--plant", plant, "--out", str(parent / "run"))
    field = "controller" if seam == "controller.kind" else seam
    _assert_one_line_error(rc, out, err, field, CLASS[seam], says, parent)
    assert len(plant_inputs) == FAIL_AT
    assert f"step {FAIL_AT} (t = 0.003 s)" in err, err


@pytest.mark.parametrize("seam", ["observer.kind", "controller.law"])
def test_observer_and_law_errors_name_the_step(tmp_path, capsys, seam):
    toml = write_case(tmp_path / "case", seam, misbehave="nan")
    rc, out, err = run_cli(capsys, "run", str(toml), "--out", str(tmp_path / "run"))
    assert rc == 2 and f"step {FAIL_AT}" in err, err


@pytest.mark.parametrize("command", ["compare", "render"])
def test_bad_plugin_through_compare_and_render(tmp_path, capsys, command, plant_inputs):
    """The other commands that run a scenario: the same line, exit 2, no output directory,
    no partial video."""
    toml = write_case(tmp_path / "case", "controller.kind", misbehave="raises")
    parent = tmp_path / "results"
    parent.mkdir()
    extra = ["--duration", "0.05"] if command == "render" else []
    rc, out, err = run_cli(capsys, command, str(toml), "--out", str(parent / "x"), *extra)
    _assert_one_line_error(rc, out, err, "controller", "Ctl", "raised ZeroDivisionError", parent)
    assert len(plant_inputs) == FAIL_AT


def test_checked_plugin_reads_through_and_reports_in_python(tmp_path):
    """In Python the same errors are PluginError; a checked plug-in still shows its own
    attributes (an observer's gain, a law's gains)."""
    sc = S.load(write_case(tmp_path, "controller.law", misbehave="shape"))
    from wmr.controllers import make_law

    law = make_law(sc.tracking, sc.plugin_path)
    assert (law.kx, law.ky, law.kth) == tuple(RHO)
    for _ in range(FAIL_AT):
        law(0.0, 0.0, 0.0, 1.0, 0.5)
    with pytest.raises(
        PluginError,
        match=r"^controller.law: 'userplug:Law': __call__\(\) "
        r"returned \(1.0, 2.0, 3.0\); expected 2 numbers$",
    ):
        law(0.0, 0.0, 0.0, 1.0, 0.5)


# --- the public surface ---------------------------------------------------------------------


def test_import_wmr_is_light_and_its_surface_resolves():
    """``import wmr`` imports neither MuJoCo nor numpy (a fresh interpreter); every name of
    ``wmr.__all__`` resolves, and the plug-in protocol is reachable from the top."""
    import subprocess
    import sys

    code = (
        "import sys, wmr; heavy = [m for m in ('mujoco', 'numpy', 'dm_control', 'scipy') "
        "if m in sys.modules]; assert not heavy, heavy; import os; "
        "assert os.environ['MUJOCO_GL']"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    import wmr
    from wmr import api

    for name in wmr.__all__:
        assert getattr(wmr, name) is not None, name
    assert (wmr.Controller, wmr.Measurement, wmr.Observer, wmr.TrackingLaw) == (
        api.Controller,
        api.Measurement,
        api.Observer,
        api.TrackingLaw,
    )
    assert wmr.run is loop.run
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        wmr.nope  # noqa: B018


@pytest.mark.parametrize("command", ["run", "compare"])
def test_cli_reports_of_a_controller_plugin(tmp_path, capsys, command):
    """A whole controller plug-in records no signal of its own: the run is scored on what the
    loop records and derives (velocity mode: the reference, e' = v - v_d and its integral),
    and compare leaves out only the observer's scores."""
    toml = write_case(tmp_path / "case", "controller.kind")
    rc, out, err = run_cli(capsys, command, str(toml), "--out", str(tmp_path / "out"))
    assert rc == 0, err
    rec = json.loads(
        (tmp_path / "out" / ("metrics.json" if command == "run" else "comparison.json")).read_text()
    )
    metrics = rec if command == "run" else rec["ideal"]
    assert {"max_abs_tau_r", "saturated_fraction"} <= set(metrics)
    assert not any(k.startswith("rms_dob_error") for k in metrics)


def test_a_trajectory_plugin_is_scored_on_the_pose_and_torques():
    """In trajectory mode a plug-in has no velocity command the loop could know: its run is
    scored on the pose error (eq. 32) and the torques, and every figure that needs a command
    or an estimate is left out rather than failing."""
    from wmr import metrics, plots
    from wmr.api import Controller

    class Hold(Controller):
        def compute(self, m):
            return 0.1, 0.1

    sc = presets.get("tuned-circle").with_duration(0.2)
    tr = loop.run(sc, "ideal", controller=Hold())
    rec = metrics.compute(tr)
    assert {"final_pos_error", "max_abs_theta_e", "max_abs_tau_r"} <= set(rec)
    assert not any(k.startswith(("rms_de", "rms_dob")) for k in rec)
    assert set(plots.run_figures(tr)) == {"torques", "path", "position_errors", "heading_error"}
