"""User plug-ins through a scenario TOML (issue 8): good ones run on both plants and reproduce
the built-ins they re-implement bit for bit; every bad one is a one-line ``wmr: error:`` naming
it (and, during a run, the step), exit status 2, nothing written, and no non-finite input ever
reaches a plant.

Each test writes its plug-in module ``userplug.py`` into its own directory: the same module
name in another directory, or edited, must be the one imported (never a cached other file).
"""

from __future__ import annotations

import importlib
import itertools
import json
import math
import os
import sys
import textwrap
import types
from pathlib import Path

import numpy as np
import pytest

from wmr import cli, loop
from wmr import scenario as S
from wmr.control.plugin_values import Checked
from wmr.control.plugins import Registry, check_methods, load_object
from wmr.errors import ConfigError, PluginError, one_line
from wmr.plants.ideal import IdealPlant
from wmr.plants.mujoco import MujocoPlant
from wmr.scenario import presets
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
        de_v, de_w = m.v - m.v_ref, m.omega - m.omega_ref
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

    from wmr.scenario.params import ControllerParams, Gains, ObserverParams, TrackingParams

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


@pytest.mark.parametrize("seam", list(GOOD))
@pytest.mark.parametrize("plant", PLANTS)  # innermost: the ids start with the plant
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
    # the built-in twin runs compiled (wmr.kernel) on both plants, never the plant's step():
    # only the plug-in's run steps the Python plant
    assert len(tr) == sc.steps + 1 and len(plant_inputs) == sc.steps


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


@pytest.mark.parametrize("misbehave,says", RUNTIME, ids=[r[0] for r in RUNTIME])
@pytest.mark.parametrize("seam", list(GOOD))
@pytest.mark.parametrize("plant", PLANTS)  # innermost: the ids start with the plant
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
    from wmr.control.laws import make_law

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
    from wmr import plots
    from wmr.analysis import metrics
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


# --- wmr.control.plugins in Python: importing, the protocol checks, the checked calls -------------
# Each test writes its plug-in modules under its own tmp_path with a fresh module name
# (plug_module), so that no test sees another's module in sys.modules.

_SEQ = itertools.count()


def plug_module(where: Path, source: str, name: str | None = None) -> str:
    """``source`` written as ``where/<name>.py`` (a fresh module name unless given); the name."""
    name = name or f"wmr_test_plug_{next(_SEQ)}"
    where.mkdir(parents=True, exist_ok=True)
    (where / f"{name}.py").write_text(textwrap.dedent(source))
    return name


def _touch_later(path: Path) -> None:
    """A new modification time for ``path``, whatever the file system's resolution."""
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))


def test_load_object_imports_from_plugin_path_once_and_restores_sys_path(tmp_path, monkeypatch):
    """A plug-in module beside the scenario is imported with its directory on sys.path (its
    sibling imports work), the directory is gone from sys.path afterwards, and the unchanged
    file is imported once: the same class every time, by an absolute or a relative path (a
    relative plugin_path is resolved against the working directory)."""
    d = tmp_path / "plugins"
    helper = plug_module(d, "K = 7\n")
    name = plug_module(
        d,
        f"""
        from {helper} import K
        class Law:
            pass
        class Outer:
            class Inner:
                pass
        """,
    )
    # a known first entry (restored after the test), so that losing it would show
    monkeypatch.setattr(sys, "path", [str(tmp_path / "first"), *sys.path])
    before = list(sys.path)
    law = load_object(f"{name}:Law", "controller.law", [str(d)])
    assert sys.path == before
    assert law.__name__ == "Law" and sys.modules[name].K == 7
    assert load_object(f"{name}:Law", "controller.law", [str(d)]) is law
    inner = load_object(f"{name}:Outer.Inner", "controller.law", [str(d)])
    assert inner is sys.modules[name].Outer.Inner
    monkeypatch.chdir(tmp_path)
    assert load_object(f"{name}:Law", "controller.law", ["plugins"]) is law
    assert sys.path == before


def test_an_edited_package_plugin_is_imported_anew(tmp_path):
    """A package plug-in is imported anew when any of its imported files is edited (its
    ``__init__.py`` or a submodule), and only then: a submodule imported later is no edit, nor
    is a stand-in without a file among its modules."""
    name = f"wmr_test_pkg_{next(_SEQ)}"
    pkg = tmp_path / name
    pkg.mkdir()
    # a stand-in object in sys.modules among its submodules (as six.moves), with no file
    shim = "import sys, types\nsys.modules[__name__ + '.shim'] = types.SimpleNamespace()\n"
    (pkg / "__init__.py").write_text(shim + "G = 1\n")
    (pkg / "law.py").write_text("H = 10\n")
    path = [str(tmp_path)]
    assert load_object(f"{name}:G", "observer.kind", path) == 1
    module = sys.modules[name]
    assert load_object(f"{name}.law:H", "observer.kind", path) == 10  # a submodule, later
    law = sys.modules[f"{name}.law"]
    assert (
        load_object(f"{name}:G", "f", path) == 1 and load_object(f"{name}.law:H", "f", path) == 10
    )
    assert sys.modules[name] is module and sys.modules[f"{name}.law"] is law  # not again
    (pkg / "law.py").write_text("H = 20\n")
    _touch_later(pkg / "law.py")
    assert load_object(f"{name}.law:H", "observer.kind", path) == 20
    assert sys.modules[name] is not module  # the package is imported anew, whole
    (pkg / "__init__.py").write_text(shim + "G = 2\n")
    _touch_later(pkg / "__init__.py")
    assert load_object(f"{name}:G", "observer.kind", path) == 2


def test_a_submodule_the_plugin_imports_after_loading_is_no_edit(tmp_path):
    """A plug-in class that imports a submodule of its package when it is built (after
    load_object returned): the next load is the same class object (one class for both
    channels' observers, module state not split), until that submodule's file is edited."""
    name = f"wmr_test_pkg_{next(_SEQ)}"
    pkg = tmp_path / name
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "helpers.py").write_text("K = 1\n")
    (pkg / "obs.py").write_text(
        "import importlib\n"
        "class Obs:\n"
        "    def __init__(self):\n"
        f"        self.k = importlib.import_module('{name}.helpers').K\n"
    )
    path = [str(tmp_path)]
    first = load_object(f"{name}.obs:Obs", "observer.kind", path)
    assert first().k == 1  # imports the helpers now
    second = load_object(f"{name}.obs:Obs", "observer.kind", path)
    assert second is first
    (pkg / "helpers.py").write_text("K = 2\n")
    _touch_later(pkg / "helpers.py")
    third = load_object(f"{name}.obs:Obs", "observer.kind", path)
    assert third is not first and third().k == 2


@pytest.mark.parametrize("namespace", [False, True], ids=["package", "namespace package"])
def test_a_package_of_the_same_name_in_another_directory_replaces_it_whole(tmp_path, namespace):
    """Two scenario directories with a package of the same name (a regular one, or a
    namespace package: no ``__init__.py``): each gets its own submodule, never the other
    directory's one left in sys.modules; modules that merely share the prefix stay."""
    name = f"wmr_test_pkg_{next(_SEQ)}"
    for value, sub in ((1, "a"), (2, "b")):
        pkg = tmp_path / sub / name
        pkg.mkdir(parents=True)
        if not namespace:
            (pkg / "__init__.py").write_text("")
        (pkg / "law.py").write_text(f"G = {value}\n")
    other = types.ModuleType(name + "_other")  # shares the prefix, not the package
    sys.modules[other.__name__] = other
    try:
        a = [str(tmp_path / "a")]
        assert load_object(f"{name}.law:G", "controller.law", a) == 1
        module = sys.modules[f"{name}.law"]
        assert load_object(f"{name}.law:G", "controller.law", a) == 1
        assert sys.modules[f"{name}.law"] is module  # the same directory: not imported again
        assert load_object(f"{name}.law:G", "controller.law", [str(tmp_path / "b")]) == 2
        assert sys.modules[other.__name__] is other
    finally:
        del sys.modules[other.__name__]


def test_a_module_imported_from_sys_path_is_never_replaced(tmp_path, monkeypatch):
    """The plug-in directory is also on sys.path and the module was imported from there (by
    a script, say): load_object uses that module, even after its file is edited."""
    d = tmp_path / "p"
    name = plug_module(d, "G = 1\n")
    monkeypatch.syspath_prepend(str(d))
    module = importlib.import_module(name)
    assert load_object(f"{name}:G", "f", [str(d)]) == 1
    (d / f"{name}.py").write_text("G = 2\n")
    _touch_later(d / f"{name}.py")
    assert load_object(f"{name}:G", "f", [str(d)]) == 1 and sys.modules[name] is module


def test_a_module_of_that_name_imported_otherwise_is_used_or_refused(tmp_path, monkeypatch):
    """A module of the plug-in's name is in sys.modules without a spec: it is used when its
    ``__file__`` is the plug-in's file, else the plug-in is refused, naming where the other
    one came from (``built-in`` when it has no file) and what to rename."""
    d = tmp_path / "p"
    name = plug_module(d, "X = 1\n")
    origin = str((d / f"{name}.py").resolve())
    # sys.modules may hold any object: a stand-in with neither __spec__ nor a module's type
    monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(__file__=origin, X=3))
    assert load_object(f"{name}:X", "f", [str(d)]) == 3
    fake = types.ModuleType(name)  # __spec__ None
    fake.__file__, fake.X = origin, 2
    monkeypatch.setitem(sys.modules, name, fake)
    assert load_object(f"{name}:X", "f", [str(d)]) == 2
    head = f"controller.law: '{name}:X': importing '{name}' raised ImportError: "
    fake.__file__ = "/elsewhere/x.py"
    with pytest.raises(PluginError) as err:
        load_object(f"{name}:X", "controller.law", [str(d)])
    assert str(err.value) == head + one_line(
        f"a module '{name}' is already imported from /elsewhere/x.py; rename {origin}", 300
    )
    del fake.__file__
    with pytest.raises(PluginError) as err:
        load_object(f"{name}:X", "controller.law", [str(d)])
    assert str(err.value) == head + one_line(
        f"a module '{name}' is already imported from built-in; rename {origin}", 300
    )


def test_load_object_messages_name_the_field_the_spec_and_what_is_wrong(tmp_path):
    """Each way an import fails is one line: the field, the spec, the module, and where it
    was searched for."""
    d, e = tmp_path / "p", tmp_path / "q"
    pkg = f"wmr_test_pkg_{next(_SEQ)}"
    (d / pkg).mkdir(parents=True)
    (d / pkg / "__init__.py").write_text("")
    bad_import = plug_module(d, "import wmr_test_no_such_module\n")
    nameless = plug_module(d, "raise ModuleNotFoundError('made up')\n")
    raises = plug_module(d, "raise RuntimeError('broken\\n   badly')\n")
    good = plug_module(d, "class Law:\n    pass\n")
    paths = [str(d), str(e)]
    searched = f"(searched {str(d)!r}, {str(e)!r} and sys.path)"
    origin = str((d / f"{good}.py").resolve())
    cases = [
        ("wmr_no_plug:C", (), "no module named 'wmr_no_plug' (searched sys.path)"),
        ("wmr_no_plug:C", paths, f"no module named 'wmr_no_plug' {searched}"),
        ("wmr_no_plug.sub:C", paths, f"no module named 'wmr_no_plug' {searched}"),
        (f"{pkg}.nope:C", paths, f"no module named '{pkg}.nope' {searched}"),
        (
            f"{bad_import}:C",
            paths,
            f"importing '{bad_import}' failed: No module named 'wmr_test_no_such_module'",
        ),
        (f"{nameless}:C", paths, f"importing '{nameless}' failed: made up"),
        (f"{raises}:C", paths, f"importing '{raises}' raised RuntimeError: broken badly"),
        (f"{good}:Nope", paths, f"'{good}' ({origin}) has no attribute 'Nope'"),
        (f"{good}:Law.nope", paths, f"'{good}' has no attribute 'nope'"),  # a class: no file
        (
            f"{pkg}:Nope",
            paths,
            f"'{pkg}' ({d.resolve() / pkg / '__init__.py'}) has no attribute 'Nope'",
        ),
    ]
    for spec, path, says in cases:
        with pytest.raises(PluginError) as err:
            load_object(spec, "observer.kind", path)
        assert str(err.value) == f"observer.kind: {spec!r}: {says}", spec


def test_a_namespace_package_without_the_attribute_names_no_file(tmp_path):
    name = f"wmr_test_ns_{next(_SEQ)}"
    (tmp_path / name).mkdir()
    with pytest.raises(PluginError) as err:
        load_object(f"{name}:Nope", "f", [str(tmp_path)])
    assert str(err.value) == f"f: '{name}:Nope': '{name}' has no attribute 'Nope'"


OBS_METHODS = {"reset": 1, "estimate": 1, "update": 2}

# An observer plug-in whose calls return (or raise) the values of ``outs`` in turn.
OBS_SOURCE = """
class Obs:
    def __init__(self, m, dt, outs=(), gain=1.0):
        if not gain > 0:
            raise ValueError(f"gain must be > 0, got {gain}")
        self.m, self.dt, self.gain, self.outs = m, dt, gain, list(outs)
    def next(self):
        out = self.outs.pop(0)
        if isinstance(out, BaseException):
            raise out
        return out
    def reset(self, de0):
        return self.next()
    def estimate(self, de):
        return self.next()
    def update(self, tau, de):
        return self.next()
    def __repr__(self):
        return f"Obs(gain={self.gain})"

class WithStep(Obs):
    def step(self, tau, de_prev, de):
        return self.next()

class Law:
    def __init__(self, outs=()):
        self.outs = list(outs)
    def __call__(self, x_e, y_e, th_e, v_r, w_r):
        return self.outs.pop(0)
"""


def _obs_registry(field: str = "observer.kind", **kw) -> Registry:
    reg = Registry(field, OBS_METHODS, **kw)
    reg.register("builtin", lambda **kwargs: ("builtin", kwargs))
    return reg


def test_registry_resolves_builtins_and_plugins(tmp_path):
    """A built-in name gives its registered factory and is built with the kwargs as they are,
    never wrapped; a plug-in path gives the imported class, built and wrapped in Checked
    (reading through to the plug-in's attributes and repr); a bad spec is refused first."""
    d = tmp_path / "p"
    mod = plug_module(d, OBS_SOURCE)
    reg = _obs_registry()
    assert reg.build("builtin", {"m": 1.0}) == ("builtin", {"m": 1.0})
    assert reg.factory(f"{mod}:Obs", [str(d)]) is sys.modules[mod].Obs
    obs = reg.build(f"{mod}:Obs", {"m": 2.0, "dt": 0.01, "gain": 3.0}, [str(d)], " (v channel)")
    assert isinstance(obs, Checked) and isinstance(obs.wrapped, sys.modules[mod].Obs)
    assert (obs.m, obs.dt, obs.gain) == (2.0, 0.01, 3.0)
    assert repr(obs) == "Checked(Obs(gain=3.0))"
    with pytest.raises(ConfigError) as err:
        reg.factory("nope", [str(d)])
    assert str(err.value) == (
        "observer.kind: 'nope' is not one of 'builtin' or 'package.module:ClassName'"
    )


def test_checked_calls_return_finite_floats_or_name_the_misfit(tmp_path):
    """An observer plug-in's estimate()/step() must return one finite number (converted to
    float), update()/reset() anything (returned as is); a non-finite or misshapen return or
    an exception is one PluginError naming the field, the plug-in, the channel and the
    method; a WmrError it raises passes unchanged; a method it lacks (step) stays absent."""
    d = tmp_path / "p"
    mod = plug_module(d, OBS_SOURCE)
    reg = _obs_registry()
    outs = [
        "anything",  # reset
        3,  # estimate: an int is a number
        np.float64(2.5),
        None,  # update
        math.nan,
        (1.0,),  # one number, not a tuple of one
        "x",
        KeyError("k"),  # update raises
        ConfigError("observer.params.gain: must be > 0"),
    ]
    obs = reg.build(f"{mod}:Obs", {"m": 1.0, "dt": 0.1, "outs": outs}, [str(d)], " (v channel)")
    assert not hasattr(obs, "step")
    assert obs.reset(0.0) == "anything"
    first, second = obs.estimate(0.0), obs.estimate(0.0)
    assert (first, second) == (3.0, 2.5) and type(first) is float and type(second) is float
    assert obs.update(0.0, 0.0) is None
    where = f"observer.kind: '{mod}:Obs' (v channel)"
    for says in (
        "estimate() returned a non-finite value nan",
        "estimate() returned (1.0,); expected a number",
        "estimate() returned 'x'; expected a number",
    ):
        with pytest.raises(PluginError) as err:
            obs.estimate(0.0)
        assert str(err.value) == f"{where}: {says}"
    with pytest.raises(PluginError) as err:
        obs.update(0.0, 0.0)
    assert str(err.value) == f"{where}: update() raised KeyError: 'k'"
    assert isinstance(err.value.__cause__, KeyError)
    with pytest.raises(ConfigError) as err:
        obs.update(0.0, 0.0)
    assert type(err.value) is ConfigError
    assert str(err.value) == "observer.params.gain: must be > 0"

    stepping = reg.build(f"{mod}:WithStep", {"m": 1.0, "dt": 0.1, "outs": [1, math.inf]}, [str(d)])
    assert stepping.step(0.0, 0.0, 0.0) == 1.0
    with pytest.raises(PluginError) as err:
        stepping.step(0.0, 0.0, 0.0)
    assert (
        str(err.value) == f"observer.kind: '{mod}:WithStep': step() returned a non-finite value inf"
    )


def test_checked_law_returns_two_finite_floats(tmp_path):
    d = tmp_path / "p"
    mod = plug_module(d, OBS_SOURCE)
    reg = Registry("controller.law", {"__call__": 5})
    law = reg.build(f"{mod}:Law", {"outs": [(1, np.float64(2.0)), 5, (math.inf, 0.0)]}, [str(d)])
    out = law(0.0, 0.0, 0.0, 1.0, 0.0)
    assert out == (1.0, 2.0) and all(type(v) is float for v in out)
    for says in ("returned 5; expected 2 numbers", "returned a non-finite value (inf, 0.0)"):
        with pytest.raises(PluginError) as err:
            law(0.0, 0.0, 0.0, 1.0, 0.0)
        assert str(err.value) == f"controller.law: '{mod}:Law': __call__() {says}"


def test_registry_returns_default_to_the_seam_and_can_be_given(tmp_path):
    """A seam not in RETURNS checks nothing it returns (the plug-in comes unwrapped); an
    explicit ``returns`` is what is checked, also for a seam that has defaults."""
    d = tmp_path / "p"
    mod = plug_module(d, OBS_SOURCE)
    spec, kwargs = f"{mod}:Obs", {"m": 1.0, "dt": 0.1, "outs": [math.nan, math.nan]}
    plain = _obs_registry("my.seam").build(spec, kwargs, [str(d)])
    assert type(plain) is sys.modules[mod].Obs and math.isnan(plain.estimate(0.0))
    unchecked = _obs_registry(returns={}).build(spec, kwargs, [str(d)])
    assert type(unchecked) is sys.modules[mod].Obs
    checked = _obs_registry("my.seam", returns={"update": 1}).build(spec, kwargs, [str(d)])
    assert math.isnan(checked.estimate(0.0))  # not listed: not checked
    with pytest.raises(PluginError, match=r"^my.seam: '.*:Obs': update\(\) returned a non-f"):
        checked.update(0.0, 0.0)


BAD_PROTOCOL = {
    # source of class C (or factory make): the line after "observer.kind: 'm:C'"
    "no update": (
        "class C:\n    def reset(self, de0): pass\n    def estimate(self, de): pass\n",
        " has no method update() (the protocol needs reset(), estimate(), update())",
    ),
    "update not callable": (
        "class C:\n    def reset(self, de0): pass\n    def estimate(self, de): pass\n"
        "    update = 3\n",
        " has no method update() (the protocol needs reset(), estimate(), update())",
    ),
    "estimate takes none": (
        "class C:\n    def reset(self, de0): pass\n    def estimate(self): pass\n"
        "    def update(self, tau, de): pass\n",
        ": estimate(self) does not accept 1 positional argument (the protocol calls "
        "estimate() with 1)",
    ),
    "update takes one": (
        "class C:\n    def reset(self, de0): pass\n    def estimate(self, de): pass\n"
        "    def update(self, tau): pass\n",
        ": update(self, tau) does not accept 2 positional arguments (the protocol calls "
        "update() with 2)",
    ),
    # a builtin without a signature is trusted, and the methods after it are still checked
    "after an unsignatured builtin": (
        "class C:\n    reset = min\n    def estimate(self, de): pass\n"
        "    def update(self, tau): pass\n",
        ": update(self, tau) does not accept 2 positional arguments (the protocol calls "
        "update() with 2)",
    ),
    "abstract": (
        "from abc import ABC, abstractmethod\nclass Base(ABC):\n    @abstractmethod\n"
        "    def update(self, tau, de): pass\n    @abstractmethod\n"
        "    def estimate(self, de): pass\n    def reset(self, de0): pass\n"
        "class C(Base):\n    pass\n",
        " does not implement estimate(), update() (abstract in its base class)",
    ),
    "not a class": ("C = 3\n", " is a int, not a class"),
    # the instance is checked too: a factory function, a class whose instance shadows a method
    "factory's object": (
        "class Half:\n    def reset(self, de0): pass\ndef C(m, dt):\n    return Half()\n",
        " has no method estimate() (the protocol needs reset(), estimate(), update())",
    ),
    "instance shadows": (
        "class C:\n    def __init__(self, m, dt):\n        self.update = None\n"
        "    def reset(self, de0): pass\n    def estimate(self, de): pass\n"
        "    def update(self, tau, de): pass\n",
        " has no method update() (the protocol needs reset(), estimate(), update())",
    ),
}


@pytest.mark.parametrize("case", list(BAD_PROTOCOL))
def test_a_plugin_that_misses_the_protocol_is_refused_naming_the_method(tmp_path, case):
    source, says = BAD_PROTOCOL[case]
    d = tmp_path / "p"
    mod = plug_module(d, source)
    with pytest.raises(PluginError) as err:
        _obs_registry().build(f"{mod}:C", {"m": 1.0, "dt": 0.1}, [str(d)], " (v channel)")
    assert str(err.value) == f"observer.kind: '{mod}:C'{says}"


def test_protocol_check_counts_arguments_as_they_are_called(tmp_path):
    """Static and class methods take no self; ``*args`` and defaults accept the call; the
    check of a bare instance (check_methods) counts its bound methods' arguments."""
    d = tmp_path / "p"
    mod = plug_module(
        d,
        """
        class C:
            def __init__(self, m, dt):
                pass
            @classmethod
            def reset(cls, de0):
                pass
            @staticmethod
            def estimate(de):
                return 0.5
            def update(self, *args, extra=1):
                pass
        """,
    )
    obs = _obs_registry().build(f"{mod}:C", {"m": 1.0, "dt": 0.1}, [str(d)])
    assert obs.estimate(1.0) == 0.5
    check_methods(obs.wrapped, OBS_METHODS, "observer.kind", "it")
    with pytest.raises(PluginError) as err:
        check_methods(sys.modules[mod].C(1.0, 0.1), {"estimate": 0}, "f", "it")
    assert str(err.value) == (
        "f: it: estimate(de) does not accept 0 positional arguments (the protocol calls "
        "estimate() with 0)"
    )


def test_a_plugin_rejecting_its_params_names_them_on_one_line(tmp_path):
    """A ConfigError of the plug-in's constructor is its own message; any other exception is
    named with the params it was given; both cut to one line of at most 300 characters."""
    d = tmp_path / "p"
    mod = plug_module(
        d,
        """
        from wmr.errors import ConfigError
        class C:
            def __init__(self, m, mode="ok"):
                if mode == "config":
                    raise ConfigError("observer.params.mode: bad\\n  news")
                if mode == "long":
                    raise ValueError("x" * 400)
                raise ValueError(f"gain must be > 0, got {mode}")
            def reset(self, de0):
                pass
            def estimate(self, de):
                return 0.0
            def update(self, tau, de):
                pass
        """,
    )
    reg = _obs_registry()
    spec = f"{mod}:C"
    cases = [
        (
            {"mode": "config"},
            " (v channel)",
            " (v channel) rejects its params: observer.params.mode: bad news",
        ),
        (
            {"mode": -1},
            " (v channel)",
            " (v channel) rejects its params {'m': 1.0, "
            "'mode': -1}: ValueError: gain must be > 0, got -1",
        ),
        (
            {"mode": "long"},
            "",
            " rejects its params {'m': 1.0, 'mode': 'long'}: ValueError: " + "x" * 297 + "...",
        ),
    ]
    for params, label, says in cases:
        with pytest.raises(PluginError) as err:
            if label:
                reg.build(spec, {"m": 1.0, **params}, [str(d)], label)
            else:
                reg.build(spec, {"m": 1.0, **params}, [str(d)])
        assert str(err.value) == f"observer.kind: {spec!r}{says}"
