"""The user-side plug-ins of ``examples/`` (issue 8): each is named by a scenario TOML beside it,
runs on both plants through the public seams, and does what its docstring says it does.

* ``type2_dob.py``: a second-order observer ``Q(s) = (2 g s + g^2) / (s + g)^2``. On the ideal
  plant the step mean of delta is exactly what the observer reconstructs, so its estimation
  error is the sampled transfer function's, to round-off; on MuJoCo within the contact
  model's difference.
* ``lookahead_law.py``: a feedback-linearising law whose look-ahead point error decays exactly
  as ``exp(-k t)`` on the kinematic loop; in closed loop it converges on both plants.
"""

from __future__ import annotations

import ast
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

from wmr import loop
from wmr import scenario as S
from wmr.control.plugins import load_object
from wmr.dynamics import pose_error
from wmr.scenario.params import ObserverParams

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PLANTS = ("ideal", "mujoco")


def test_examples_use_only_the_public_api():
    """A user plug-in needs nothing of wmr but :mod:`wmr.api` (issue 8: "written only against
    the public API"), and stays short enough to read at a glance."""
    for path in sorted(EXAMPLES.glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("wmr"):
                assert node.module == "wmr.api", f"{path.name} imports {node.module}"
            if isinstance(node, ast.Import):
                assert all(
                    not a.name.startswith("wmr") or a.name == "wmr.api" for a in node.names
                ), path.name
        assert len(path.read_text().splitlines()) <= 70, path.name


def test_each_example_has_a_scenario_that_names_it():
    named = set()
    for toml in EXAMPLES.glob("*.toml"):
        sc = S.load(toml)
        assert sc.plugin_path == (str(EXAMPLES),)  # the default: the TOML's own directory
        named |= {
            s.split(":")[0]
            for s in (sc.observer.kind, sc.tracking.law, sc.controller.kind)
            if ":" in s
        }
    assert named == {p.stem for p in EXAMPLES.glob("*.py")}


# --- the second-order observer --------------------------------------------------------------


def _type2_discrete(gamma: float, dt: float):
    """The ZOH discretization ``(Phi, G, C)`` of Q(s), written out here independently of the
    example (same realization, so the comparison below is to round-off)."""
    g = gamma
    a = np.array([[0.0, 1.0], [-g * g, -2.0 * g]])
    c = np.array([[g * g, 2.0 * g]])
    phi, G, *_ = cont2discrete((a, np.array([[0.0], [1.0]]), c, np.zeros((1, 1))), dt)
    return phi, G, c


def _error_gain(gamma: float, dt: float, w: float) -> float:
    """``|delta - delta_hat| / A`` of the sampled observer for ``delta = A sin(w t)``: delta_hat
    is ``Q_d(z)`` of the step mean, whose phasor is ``(e^{j w dt} - 1) / (j w dt)`` times that
    of delta at the step's start."""
    phi, G, c = _type2_discrete(gamma, dt)
    z = np.exp(1j * w * dt)
    q = (c @ np.linalg.solve(z * np.eye(2) - phi, G))[0, 0]
    return abs(1.0 - q * (z - 1.0) / (1j * w * dt))


def _fit(t, y, w):
    """Least-squares ``y = c0 + a cos(w t) + b sin(w t)`` over whole periods: (amplitude, c0)."""
    basis = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
    (c0, a, b), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return math.hypot(a, b), c0


@pytest.fixture(scope="module")
def type2_runs():
    sc = S.load(EXAMPLES / "type2_dob.toml")
    return sc, {plant: loop.run(sc, plant) for plant in PLANTS}


@pytest.mark.parametrize("plant", PLANTS)
def test_type2_dob_error_is_its_transfer_function(type2_runs, plant):
    """Steady estimation error of the 1 Hz disturbances over t in [2, 6) s (4 whole periods;
    the observer's transient, (1 + g t) e^{-g t}, is 1e-16 by t = 2 s; the ramp starts at 6 s)
    against ``|1 - H|`` at w = 2 pi rad/s, gamma = 20 rad/s: 0.0898 of A, where the paper's
    first-order DOB leaves w / sqrt(w^2 + gamma^2) = 0.30."""
    sc, traces = type2_runs
    tr = traces[plant]
    assert tr.meta["controller"]["observer"] == "type2_dob:Type2DOB"
    gamma, w, dt = 20.0, 2.0 * math.pi, sc.control_dt
    exact = _error_gain(gamma, dt, w)
    # the continuous |1 - Q(j w)| = w^2 / (w^2 + g^2); sampling shifts it by O(w dt g dt)
    assert exact == pytest.approx(w * w / (w * w + gamma * gamma), rel=2e-4)
    t = tr["t"]
    win = (t >= 2.0) & (t < 6.0 - 0.5 * dt)
    for ch, amplitude in (("v", 2.0), ("w", 0.5)):
        err = (tr[f"delta_{ch}"] - tr[f"delta_hat_{ch}"])[win]
        amp, offset = _fit(t[win], err, w)
        if plant == "ideal":
            # exact: the ideal plant integrates m e'' = tau - delta in closed form, so the
            # observer reconstructs the true step mean; what is left is round-off (m/dt = 9e3
            # times the rounding of e', ~1e-12 N), measured 4e-14 relative
            assert amp / amplitude == pytest.approx(exact, rel=1e-9)
            assert abs(offset) < 1e-10 * amplitude
        else:
            # contact physics: the injected delta is not all the robot feels (tyre creep, the
            # caster bogie: a constant effective disturbance of ~3e-3 N on v, measured); the
            # sinusoidal part agrees with the ideal plant's within 0.1 % (measured 0.09 %;
            # the rejection study's plants agree within 0.4 %)
            ideal = _fit(
                t[win],
                (traces["ideal"][f"delta_{ch}"] - traces["ideal"][f"delta_hat_{ch}"])[win],
                w,
            )[0]
            assert amp == pytest.approx(ideal, rel=2e-3)
            assert abs(offset) < 5e-3 * amplitude


@pytest.mark.parametrize("plant", PLANTS)
def test_type2_dob_follows_a_ramp_the_first_order_dob_lags(plant):
    """A 1 N/s ramp on v (6 s to 8 s). The first-order DOB lags it by slope / gamma = 0.05 N;
    the sampled type-2 observer's steady error is ``slope dt (tau - 1/2)`` with ``tau = C (I -
    Phi)^-2 G`` its DC delay in steps (the step mean leads delta(t_k) by half a step),
    ~ slope gamma dt^2 / 6 = 3.3e-6 N."""
    sc = S.load(EXAMPLES / "type2_dob.toml")
    ramp = replace(sc, disturbances=tuple(d for d in sc.disturbances if d.kind == "ramp"))
    first = replace(ramp, observer=ObserverParams(kind="dob", gamma=(20.0, 20.0)))
    k8 = round(8.0 / sc.control_dt)  # end of the ramp: 2 s = 40 / gamma of it behind us
    e2 = {name: loop.run(s, plant) for name, s in (("type2", ramp), ("first", first))}
    err = {name: tr["delta_v"] - tr["delta_hat_v"] for name, tr in e2.items()}
    phi, G, c = _type2_discrete(20.0, sc.control_dt)
    lag = (c @ np.linalg.solve(np.eye(2) - phi, np.linalg.solve(np.eye(2) - phi, G)))[0, 0]
    steady = 1.0 * sc.control_dt * (lag - 0.5)
    assert steady == pytest.approx(20.0 * sc.control_dt**2 / 6.0, rel=1e-2)
    if plant == "ideal":
        assert err["type2"][k8] == pytest.approx(steady, rel=1e-6)  # round-off of 1e-12 N
        # the first-order lag slope (1 - e^{-gamma T}) / gamma plus its own half-step terms
        assert err["first"][k8] == pytest.approx(0.05, rel=1e-4)
    else:
        # MuJoCo adds an effective disturbance of its own (tyre creep, ~3e-3 N, which drifts
        # by 1.7e-4 N as the drive force grows over the ramp: measured); both observers see
        # it alike, so their difference is the ideal plant's within 2e-5 N (measured 5.5e-6)
        assert err["type2"][k8] - err["first"][k8] == pytest.approx(steady - 0.05, abs=2e-5)


# --- the look-ahead law ---------------------------------------------------------------------


def _law():
    return load_object("lookahead_law:LookAheadLaw", "test", [str(EXAMPLES)])


def test_lookahead_law_zero_error_gives_the_reference():
    law = _law()(b=1.0, k=0.3)
    assert law(0.0, 0.0, 0.0, 2.0, 1.0) == (2.0, 1.0)
    with pytest.raises(ValueError, match="b"):
        _law()(b=0.0, k=0.3)


def test_lookahead_point_error_decays_exactly_at_rate_k():
    """The kinematic loop (eq. 8 with v = v_c, omega = omega_c; reference eq. 31) integrated to
    1e-11: the look-ahead point's distance to the reference's is ``d(0) exp(-k t)``, and the
    heading (the zero dynamics) converges, so the pose error does too."""
    b, k, v_r, w_r = 1.0, 0.3, 2.0, 1.0
    law = _law()(b=b, k=k)

    def rhs(t, s):
        x, y, th, xr, yr, thr = s
        v, w = law(*pose_error(x, y, th, xr, yr, thr), v_r, w_r)
        return [
            v * math.cos(th),
            v * math.sin(th),
            w,
            v_r * math.cos(thr),
            v_r * math.sin(thr),
            w_r,
        ]

    s0 = [-2.0, -1.0, -0.5, 0.0, 0.0, 0.0]
    ts = np.linspace(0.0, 20.0, 41)
    sol = solve_ivp(rhs, (0.0, 20.0), s0, t_eval=ts, rtol=1e-11, atol=1e-12, method="DOP853")
    x, y, th, xr, yr, thr = sol.y
    dist = np.hypot(
        xr + b * np.cos(thr) - x - b * np.cos(th), yr + b * np.sin(thr) - y - b * np.sin(th)
    )
    # integration error: rtol 1e-11 over 20 s, relative to a distance down to 6e-3 of d(0)
    np.testing.assert_allclose(dist, dist[0] * np.exp(-k * ts), rtol=1e-7)
    final = pose_error(x[-1], y[-1], th[-1], xr[-1], yr[-1], thr[-1])
    assert math.hypot(final[0], final[1]) < 2.0 * dist[-1]
    assert abs(final[2]) < 1e-3  # theta_e' ~ -(v_r / b) theta_e, driven by the point error


@pytest.mark.parametrize("plant", PLANTS)
def test_lookahead_law_converges_in_closed_loop(plant):
    """tuned-circle's loop with the look-ahead law from E_p(0) = (2, 1, 0.5): the position
    error falls from 2.24 m to 1.4e-4 m in 30 s on the ideal plant (measured; the velocity
    loop's lag slows the kinematic exp(-k t)), and on MuJoCo to a steady ~3 mm (measured
    2.7 mm): the contact robot's velocity offset of ~1e-3 m/s (tyre creep) divided by k."""
    sc = S.load(EXAMPLES / "lookahead_law.toml")
    tr = loop.run(sc, plant)
    assert tr.meta["controller"]["law"] == "lookahead_law:LookAheadLaw"
    pos = np.hypot(tr["x_e"], tr["y_e"])
    assert pos[0] == pytest.approx(math.hypot(2.0, 1.0), rel=1e-12)
    bound = 1e-3 if plant == "ideal" else 6e-3
    assert pos[-1] < bound and abs(tr["theta_e"][-1]) < 1e-3
    # the motors never saturate: the law asks for at most 0.96 N m of the 1.5 N m
    assert max(np.abs(tr["tau_r"]).max(), np.abs(tr["tau_l"]).max()) < 1.0


# --- docs/controllers.md "Bring your own controller" (its first example is also the README's) ----


def _python_blocks(text: str) -> list[str]:
    import re

    return re.findall(r"```python\n(.*?)```", text, re.S)


def _docs_blocks() -> list[str]:
    """The Python blocks of docs/controllers.md's "Bring your own controller"."""
    text = (EXAMPLES.parent / "docs" / "controllers.md").read_text()
    section = text[text.index("## Bring your own controller") :]
    section = section[: section.index("\n## ", 1)]
    return _python_blocks(section)


def test_readme_controller_example_is_the_docs_one():
    """The README's first Python block is the controller example of docs/controllers.md, as
    written there (the test below runs it)."""
    readme = _python_blocks((EXAMPLES.parent / "README.md").read_text())
    assert readme and readme[0] == _docs_blocks()[0]
    assert "class WheelSpeedPI(wmr.Controller)" in readme[0]


def test_readme_controller_example_runs_and_its_pi_loop_settles(capsys):
    """The README's 20-line example as written (its first Python block). Its PI holds each
    wheel's mean speed at the reference's over whole disturbance periods, so on the ideal plant
    (v = r (w_r + w_l) / 2 exactly) the mean v error over the last 2 s is zero to round-off; on
    MuJoCo v is the encoders' speed plus the tyre creep, so the mean error is the mean slip
    (measured -1.8e-4 m/s). The yaw error decays (ratio of the means over [8, 10] and [6, 8] s:
    0.49 ideal, 0.37 MuJoCo, measured)."""
    ns: dict = {}
    code = _python_blocks((EXAMPLES.parent / "README.md").read_text())[0]
    exec(compile(code, "README.md", "exec"), ns)
    assert capsys.readouterr().out.count("wheel PI") == 2
    sc = ns["sc"]
    for plant in PLANTS:
        tr = loop.run(sc, plant, controller=ns["WheelSpeedPI"]())
        t = tr["t"]
        end = sc.duration - 0.5 * sc.control_dt  # [8, 10) s: whole periods of 10 and 20 Hz
        last, before = (t >= 8.0) & (t < end), (t >= 6.0) & (t < 8.0 - 0.5 * sc.control_dt)
        err_v = np.mean(tr["v"][last]) - 2.0
        if plant == "ideal":
            assert abs(err_v) < 1e-9
        else:  # the creep, recorded as slip_v = v_body - v_enc; 1e-6 m/s: its own ripple
            assert err_v == pytest.approx(np.mean(tr["slip_v"][last]), abs=1e-6)
            assert abs(err_v) > 1e-5  # and it is there
        assert abs(np.mean(tr["omega"][last]) - 1.0) < 0.6 * abs(np.mean(tr["omega"][before]) - 1.0)
        assert tr.meta["controller"] == {"name": "WheelSpeedPI"}


def test_readme_environment_example_writes_a_video(tmp_path):
    pytest.importorskip("gymnasium")
    code = _docs_blocks()[1]
    code = code.replace(
        'scenario="tuned-circle"', 'scenario="tuned-circle", overrides={"duration": 0.2}'
    )
    code = code.replace('"episode.mp4"', repr(str(tmp_path / "episode.mp4")))
    ns: dict = {}
    exec(compile(code, "docs/controllers.md", "exec"), ns)
    assert len(ns["frames"]) == 200 // 33  # steps 33, 66, ..., 198
    assert (tmp_path / "episode.mp4").stat().st_size > 0
    assert len(ns["trace"]) == 201 and ns["trace"].meta["controller"]["name"] == "agent"
