"""A controller that cannot work is said to, before and after the run (issue 20).

Before: :mod:`wmr.analysis.stability`'s state matrix of the sampled loop against closed forms (a PD
on the sampled double integrator has a characteristic polynomial written by hand; the matched DOB
and TDE add only their own, known eigenvalues), and its spectral radius against the loop
itself: on the ideal plant without limit or disturbance, a gain just below the predicted bound
decays and just above it grows, at the predicted rate, for every observer, a plant whose
inertia differs from the controller's and a DC motor. Then the warning line of ``wmr run``.

After: :func:`wmr.analysis.metrics.command_saturation` on synthetic traces (its definition), and the
``kp = 1e9`` run of the issue on the robot's 1.5 N m motors: exit 0, flagged in metrics.json
and in the summary line; a preset run is not.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

from wmr import cli, loop, scenario
from wmr.actuators import ActuatorSpec
from wmr.analysis import metrics, stability
from wmr.control.paper_controller import PaperController
from wmr.control.plugins import is_plugin
from wmr.errors import EXIT_DIVERGED
from wmr.plants import nominal_robot
from wmr.plants.damped import phis
from wmr.plants.ideal import IdealPlant
from wmr.scenario import InitialState, Scenario, presets
from wmr.scenario.params import Gains, ObserverParams
from wmr.scenario.references import VelocityReference
from wmr.trace import Trace

ROBOT = nominal_robot()
DT = 1e-3
UNLIMITED = ActuatorSpec(torque_limit=math.inf)


def _pd_roots(kp: float, kd: float, g: float, dt: float = DT) -> np.ndarray:
    """Roots of the sampled PD loop without observer, by hand: ``(z - 1) E' = g T``,
    ``(z - 1) E = dt/2 (z + 1) E'`` (trapezoidal), ``T = -kp E - kd E'`` give
    ``(z - 1)^2 + g kd (z - 1) + g kp dt/2 (z + 1) = 0``, i.e.
    ``z^2 + (g kd + g kp dt/2 - 2) z + (1 - g kd + g kp dt/2) = 0``."""
    h = 0.5 * g * kp * dt
    return np.sort_complex(np.roots([1.0, g * kd + h - 2.0, 1.0 - g * kd + h]))


def _eig(phi) -> np.ndarray:
    return np.sort_complex(np.linalg.eigvals(phi).astype(complex))


# Both are backward stable, and the roots compared are simple: the closest pair (the presets'
# lightly damped complex pair, 2 wn dt sqrt(1 - zeta^2) ~ 1e-3 apart) is conditioned ~1e3, so
# each side is good to ~1e-13 (measured: at most 1.6e-13). Relative to max(1, |z|): kp = 1e9
# puts a root at 52.
ROOT_TOL = 1e-12

GAINS = [
    (5.76, 10.08),  # tuned-velocity's v channel
    (3.5, 0.6),  # the paper's: a lightly damped pair 3e-5 inside the unit circle
    (1.8, 4.2),  # tuned-velocity's omega channel
    (1e9, 10.0),  # the kp: two real roots, one at -52
    (1e7, 2.3e4),  # past kd = 2 m / dt: a root beyond -1
]


def _close(a, b) -> bool:
    return bool(np.all(np.abs(a - b) <= ROOT_TOL * np.maximum(1.0, np.abs(b))))


@pytest.mark.parametrize("kp, kd", GAINS)
@pytest.mark.parametrize("m_true", [9.0, 5.0, 11.7])
def test_pd_without_observer_is_the_hand_written_polynomial_on_the_true_inertia(kp, kd, m_true):
    phi = stability.state_matrix(kp, kd, 9.0, m_true, DT, "none")
    assert phi.shape == (2, 2)
    assert _close(_eig(phi), _pd_roots(kp, kd, DT / m_true))
    # without an observer the nominal inertia enters nowhere
    assert np.array_equal(phi, stability.state_matrix(kp, kd, 1.0, m_true, DT, "none"))
    assert stability.spectral_radius(phi) == pytest.approx(
        max(abs(_pd_roots(kp, kd, DT / m_true))), rel=ROOT_TOL
    )


@pytest.mark.parametrize("kp, kd", GAINS)
@pytest.mark.parametrize("gamma", [8.0, 20.0, 300.0])
def test_matched_dob_adds_only_its_own_pole(kp, kd, gamma):
    """With the nominal inertia the true one, the step-mean disturbance the DOB sees is 0, so
    ``delta_hat_{k+1} = a delta_hat_k``: the loop is the PD's and ``a = exp(-gamma dt)``."""
    phi = stability.state_matrix(kp, kd, 9.0, 9.0, DT, "dob", gamma=gamma)
    want = np.sort_complex(np.append(_pd_roots(kp, kd, DT / 9.0), math.exp(-gamma * DT)))
    assert _close(_eig(phi), want)


@pytest.mark.parametrize("kp, kd", GAINS)
def test_matched_tde_adds_a_double_zero(kp, kd):
    """The TDE's estimate is the previous step's exact mean disturbance, 0 when matched: two
    eigenvalues at 0 (a defective pair: computed to sqrt(eps |Phi|) ~ 1e-8, hence 1e-6),
    the rest the PD's."""
    ev = _eig(stability.state_matrix(kp, kd, 5.0, 5.0, DT, "tde"))
    big = np.sort_complex(ev[np.argsort(np.abs(ev))[2:]])
    assert np.max(np.abs(ev[np.argsort(np.abs(ev))[:2]])) < 1e-6
    assert _close(big, _pd_roots(kp, kd, DT / 5.0))


@pytest.mark.parametrize("kp, kd", GAINS)
def test_dc_motor_lowers_the_plant_gain_to_phi1_over_m(kp, kd):
    """The driver's back-EMF feed-forward at the sampled speed and the held voltage give
    ``x_{k+1} = x_k + phi_1 tau_k / m``: the PD's polynomial with ``g = (1 - e^{-a dt}) /
    (a m)``, ``a = b / m``."""
    b = ActuatorSpec(kind="dc").channel_damping(ROBOT.r, ROBOT.R)[0]
    a = b / 9.0
    g = -math.expm1(-a * DT) / (a * 9.0)
    assert g == pytest.approx(phis(a, DT)[1] / 9.0, rel=1e-13)  # expm against the closed form
    assert g < DT / 9.0
    phi = stability.state_matrix(kp, kd, 9.0, 9.0, DT, "none", damping=b)
    assert _close(_eig(phi), _pd_roots(kp, kd, g))


def test_without_kp_the_integral_is_not_a_state_of_the_loop():
    """kp = 0: e is recorded, never fed back; its eigenvalue 1 is left out. What is left is
    ``e'_{k+1} = (1 - g kd) e'_k`` (observer none), or with the DOB also ``a``."""
    phi = stability.state_matrix(0.0, 5.0, 9.0, 9.0, DT, "none")
    assert phi.shape == (1, 1) and phi[0, 0] == 1.0 - 5.0 * DT / 9.0
    phi = stability.state_matrix(0.0, 5.0, 9.0, 9.0, DT, "dob", gamma=20.0)
    assert _close(_eig(phi), np.sort_complex(np.array([1.0 - 5.0 * DT / 9.0, math.exp(-0.02)])))
    # no gain at all: the velocity error is never corrected, exactly marginal
    assert stability.spectral_radius(stability.state_matrix(0.0, 0.0, 9.0, 9.0, DT, "none")) == 1.0


def test_verdict_margin_and_an_overflowing_matrix():
    m = stability.MARGIN
    assert stability.verdict(1.0 - 2 * m) == "stable"
    assert stability.verdict(1.0 - m) == "marginal" == stability.verdict(1.0)
    assert stability.verdict(1.0 + m) == "marginal"
    assert stability.verdict(1.0 + 2 * m) == "unstable"
    assert stability.spectral_radius(np.array([[math.inf]])) == math.inf
    p = stability.Prediction((math.inf, 0.5), DT, "dob")
    assert p.record() == {
        "spectral_radius": {"v": "inf", "omega": 0.5},
        "verdict": {"v": "unstable", "omega": "stable"},
        "stable": False,
    }
    json.dumps(p.record(), allow_nan=False)  # metrics.json's writer refuses NaN and inf


# --- the prediction against the loop ----------------------------------------------------------

TRUE = replace(ROBOT, m_v=1.3 * ROBOT.m_v)  # the plant is 30 % heavier than the controller thinks
KP = TRUE.m_v / DT**2  # keeps the slow PD root away from 1 (module docstring of the test below)
N, M = 3000, 1500  # steps run, and the step from which the growth is measured
DC_HIGH_VOLTAGE = ActuatorSpec(kind="dc", torque_limit=math.inf, supply_voltage=1e6)


def _rho(kd, observer, actuator, m_true=TRUE.m_v, damping=None):
    b = actuator.channel_damping(TRUE.r, TRUE.R)[0] if damping is None else damping
    phi = stability.state_matrix(
        KP, kd, ROBOT.m_v, m_true, DT, observer, gamma=20.0, eso_bandwidth=40.0, damping=b
    )
    return stability.spectral_radius(phi), phi


def _bound(observer, actuator) -> float:
    """The kd [N s/m] at which the v loop's spectral radius crosses 1 upward (kd ~ 2 m / dt:
    the derivative gain the sample rate can take), bracketed on a grid, then brentq."""
    grid = np.linspace(1.0, 4.0, 31) * TRUE.m_v / DT
    above = [_rho(k, observer, actuator)[0] > 1.0 for k in grid]
    i = above.index(True)
    assert i > 0 and not above[i - 1]
    return brentq(lambda k: _rho(k, observer, actuator)[0] - 1.0, grid[i - 1], grid[i], xtol=1e-9)


def _simulate(kd, observer, actuator):
    sc = Scenario(
        name="bound",
        mode="velocity",
        duration=N * DT,
        reference=VelocityReference(v=0.0, omega=0.0),
        gains=Gains(kp=(KP, 5.76), kd=(kd, 4.2)),
        observer=ObserverParams(kind=observer, gamma=20.0, eso_bandwidth=40.0),
        initial=InitialState(v=0.01, omega=0.01),
        actuator=actuator,
    )
    plant = IdealPlant(TRUE, DT, actuator=actuator).built_for(sc)
    return sc, loop.run(sc, plant, PaperController(sc, ROBOT))


@pytest.mark.parametrize(
    "observer, actuator",
    [
        ("none", UNLIMITED),
        ("dob", UNLIMITED),
        ("tde", UNLIMITED),
        ("eso", UNLIMITED),
        ("dob", DC_HIGH_VOLTAGE),  # 1e6 V: the motor never runs out of voltage here
    ],
)
def test_just_below_the_bound_decays_and_just_above_grows_at_rho_per_step(observer, actuator):
    """The controller built on the nominal robot drives a plant of 1.3x its m_v with no limit
    and no disturbance, from e' = 0.01 m/s. At kd 0.1 % below / above the predicted bound,
    ``|e'_N / e'_M|^(1 / (N - M))`` must be the spectral radius (< 1 / > 1).

    Tolerance 1e-12 relative: ``e'_n`` is a sum of the modes, the dominant one ``c rho^n``;
    the others' share at step M is at most ``(|lambda_2| / rho)^M`` times their initial share
    (asserted below 1e-10 for each case: the large kp puts the slow PD root near 0, not near
    1), and rounding adds ~eps per step to log|e'| (2e-16 in the rate; measured: |error| <=
    2.5e-15)."""
    kd_star = _bound(observer, actuator)
    for factor, decays in ((1.0 - 1e-3, True), (1.0 + 1e-3, False)):
        kd = kd_star * factor
        rho, phi = _rho(kd, observer, actuator)
        lam = np.sort(np.abs(np.linalg.eigvals(phi)))
        assert (lam[-2] / lam[-1]) ** M < 1e-10  # the dominant mode alone is left by step M
        sc, tr = _simulate(kd, observer, actuator)
        de = tr["de_v"]
        rate = (abs(de[N]) / abs(de[M])) ** (1.0 / (N - M))
        assert rate == pytest.approx(rho, rel=1e-12)
        assert bool(abs(de[N]) < abs(de[M])) is decays and (rho < 1.0) is decays
        pred = stability.predict(sc, ROBOT, TRUE, actuator)
        assert pred.spectral_radius[0] == rho
        assert pred.verdicts == ("stable" if decays else "unstable", "stable")
        if decays:
            # the true inertia and the DC motor's damping are what the loop runs on: with the
            # nominal inertia as the plant's, or without the back-EMF, the prediction is wrong
            assert _rho(kd, observer, actuator, m_true=ROBOT.m_v)[0] > 1.0
            if actuator.kind == "dc":
                assert _rho(kd, observer, actuator, damping=0.0)[0] > 1.0


def test_presets_are_predicted_stable_and_plugins_are_not_analysed():
    analysed = 0
    for name, sc in presets.catalog().items():
        p = stability.predict(sc, nominal_robot(sc.robot))
        if is_plugin(sc.controller.kind):  # the excitation scenarios' open-loop controller
            assert p is None, name
            continue
        analysed += 1
        assert p.stable and p.warning() is None, name
        # the slowest preset mode: the paper's lightly damped pair, exp(-kd dt / 2 m) ~ 1 - 3.3e-5
        assert max(p.spectral_radius) < 1.0 - 3e-5, name
    assert analysed >= 11  # the paper's, the tuned and the study scenarios at least
    sc = presets.get("tuned-velocity")
    plug = replace(sc, observer=ObserverParams(kind="type2_dob:Type2DOB"))
    assert stability.predict(plug, ROBOT) is None


# --- command saturation: the definition on synthetic traces ----------------------------------


def _trace(tau_r, tau_l, limit=1.5, **more) -> Trace:
    sig = {"t": np.arange(len(tau_r)) * DT, "tau_r": np.asarray(tau_r, float)}
    sig["tau_l"] = np.asarray(tau_l, float)
    sig.update({k: np.asarray(v, float) for k, v in more.items()})
    meta = {} if limit is None else {"torque_limit": [[-limit, limit], [-limit, limit]]}
    return Trace(sig, meta)


def test_command_saturation_counts_samples_strictly_past_10x_per_wheel():
    # right: 2 of 4 samples past 10x (15 N m exactly is not past it); left: 3 of 4 (negative
    # counts by magnitude against lo)
    tr = _trace([0.0, 15.0, 15.1, -30.0], [-16.0, -20.0, 1.0, 45.0])
    sat = metrics.command_saturation(tr)
    assert sat == {
        "limit": 1.5,
        "compared": "command",
        "fraction_over_10x": 0.75,
        "max_ratio": 30.0,
        "flagged": True,
    }
    # exactly half the samples is not "most of the run"
    assert not metrics.command_saturation(_trace([0.0, 16.0], [0.0, 0.0]))["flagged"]
    assert metrics.command_saturation(_trace([16.0, 16.0, 0.0], [0.0] * 3))["flagged"]


def test_command_saturation_prefers_the_demand_and_needs_a_limit():
    tr = _trace([1.5, 1.5], [1.5, 1.5], tau_r_demand=[100.0, 100.0], tau_l_demand=[0.0, 0.0])
    sat = metrics.command_saturation(tr)
    assert sat["compared"] == "demand" and sat["fraction_over_10x"] == 1.0 and sat["flagged"]
    assert sat["max_ratio"] == 100.0 / 1.5
    assert metrics.command_saturation(_trace([1e9], [1e9], limit=None)) is None
    assert metrics.checks(_trace([1e9], [1e9], limit=None)) == {}


# --- the command line ----------------------------------------------------------------------

KP_1E9 = """name = "kp1e9"
mode = "velocity"
duration = 0.2
[reference]
v = 1.0
omega = 0.5
[controller]
kp = [1e9, 1e9]
kd = [10.0, 4.0]
"""


def _cli(capsys, *argv):
    rc = cli.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_kp_1e9_is_warned_before_runs_anyway_and_is_flagged_after(tmp_path, capsys):
    """The issue's case on the default 1.5 N m motors (observer: the default DOB, gamma = 8).

    Exit 0: the run completed and its files are a result (users study unstable gains too;
    exit 3 means the loop left the meaningful states, which the clipped plant never does
    here); the warning before and the flag after are what say it cannot work."""
    (tmp_path / "s.toml").write_text(KP_1E9)
    out = tmp_path / "o"
    rc, stdout, err = _cli(capsys, "run", tmp_path / "s.toml", "--out", out, "--no-figures")
    assert rc == 0
    # matched DOB: rho is the PD's largest root (test above), by hand for m_v = 9, m_w = 5 kg
    rho_v = max(abs(_pd_roots(1e9, 10.0, DT / ROBOT.m_v)))
    rho_w = max(abs(_pd_roots(1e9, 4.0, DT / ROBOT.m_w)))
    assert (f"{rho_v:.4g}", f"{rho_w:.4g}") == ("52.48", "96.96")
    assert err == (
        "wmr: warning: controller: sampled loop unstable on the v channel (spectral radius "
        "52.48) and on the omega channel (spectral radius 96.96) at control_dt = 0.001 s "
        "(controller.kp, controller.kd, observer.gamma); running anyway\n"
    )
    tr = Trace.load(out / "trace.npz")
    assert len(tr) == 201  # the run happened, to its end
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["status"] == "completed"
    pv, pw = rec["predicted"]["spectral_radius"]["v"], rec["predicted"]["spectral_radius"]["omega"]
    assert pv == pytest.approx(rho_v, rel=ROOT_TOL) and pw == pytest.approx(rho_w, rel=ROOT_TOL)
    assert rec["predicted"]["stable"] is False
    assert rec["predicted"]["verdict"] == {"v": "unstable", "omega": "unstable"}
    # after the run: recounted from the trace. Sample 0 is the PD's first command (e = 0:
    # 0.6 N m); from step 1 on kp e alone is ~1e6 N against 15 N m
    ratio = {s: np.abs(tr[f"tau_{s}"]) / 1.5 for s in "rl"}
    assert all(np.count_nonzero(r > 10.0) == 200 for r in ratio.values())
    sat = rec["command_saturation"]
    assert sat == {
        "limit": 1.5,
        "compared": "command",
        "fraction_over_10x": 200 / 201,
        "max_ratio": max(float(np.max(r)) for r in ratio.values()),
        "flagged": True,
    }
    assert np.max(np.abs(tr["tau_r_applied"])) == 1.5 and sat["max_ratio"] > 1e6
    first = stdout.splitlines()[0]
    assert re.fullmatch(
        r"kp1e9 \[ideal\]: 0\.2 s simulated, 200 steps, \d+\.\d\d s wall; flagged: the command "
        r"exceeded 10x the 1\.5 N m torque limit on 99\.5 % of the samples \(up to "
        + re.escape(f"{sat['max_ratio']:.3g}")
        + r"x; metrics\.json: command_saturation\)",
        first,
    ), first


def test_a_preset_run_is_neither_warned_nor_flagged(tmp_path, capsys):
    out = tmp_path / "o"
    rc, stdout, err = _cli(
        capsys, "run", "tuned-velocity", "--duration", "0.5", "--out", out, "--no-figures"
    )
    assert rc == 0 and err == ""
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["predicted"]["stable"] is True
    assert rec["predicted"]["verdict"] == {"v": "stable", "omega": "stable"}
    sat = rec["command_saturation"]
    assert sat["compared"] == "demand" and sat["fraction_over_10x"] == 0.0
    assert not sat["flagged"] and 0.0 < sat["max_ratio"] < 1.0
    assert "flagged" not in stdout


PLUGIN = '''
from wmr.api import Controller


class Huge(Controller):
    """100 N m on each wheel, whatever happens: 66.7x the 1.5 N m limit."""

    def compute(self, m):
        return 100.0, -100.0
'''


def test_a_plugin_controller_is_not_analysed_but_its_command_is_flagged(tmp_path, capsys):
    (tmp_path / "huge_ctl.py").write_text(PLUGIN)
    (tmp_path / "s.toml").write_text(
        'name = "huge"\nmode = "velocity"\nduration = 0.05\n[reference]\nv = 1.0\n'
        '[controller]\nkind = "huge_ctl:Huge"\n'
    )
    out = tmp_path / "o"
    rc, stdout, err = _cli(capsys, "run", tmp_path / "s.toml", "--out", out, "--no-figures")
    assert rc == 0 and err == ""  # no model of a plug-in: nothing predicted, nothing said
    rec = json.loads((out / "metrics.json").read_text())
    assert "predicted" not in rec and "predicted" not in Trace.load(out / "trace.npz").meta
    assert rec["command_saturation"]["fraction_over_10x"] == 1.0
    assert rec["command_saturation"]["max_ratio"] == 100.0 / 1.5
    assert "; flagged: the command exceeded 10x the 1.5 N m torque limit on 100 % " in stdout


def test_marginal_gains_are_warned_as_marginal(tmp_path, capsys):
    """No gain on v, no observer: the velocity error is never corrected (rho = 1 exactly)."""
    (tmp_path / "s.toml").write_text(
        'name = "open"\nmode = "velocity"\nduration = 0.01\n[reference]\nv = 1.0\n'
        '[controller]\nkp = [0.0, 1.8]\nkd = [0.0, 4.2]\n[observer]\nkind = "none"\n'
    )
    rc, _, err = _cli(capsys, "run", tmp_path / "s.toml", "--out", tmp_path / "o", "--no-figures")
    assert rc == 0
    assert err == (
        "wmr: warning: controller: sampled loop marginally stable on the v channel (spectral "
        "radius 1) at control_dt = 0.001 s (controller.kp, controller.kd, no observer); "
        "running anyway\n"
    )


def test_a_run_that_diverges_after_the_warning_says_both(tmp_path, capsys):
    """kp = 1e12 on the paper's unlimited motors: warned, then it diverges (exit 3) and says
    that in its one error line; the partial trace's metrics.json keeps the prediction."""
    text = scenario.dumps(presets.get("paper-velocity").with_duration(1.0))
    (tmp_path / "s.toml").write_text(text.replace("kp = [3.5, 3.5]", "kp = [1e12, 1e12]"))
    out = tmp_path / "o"
    rc, _, err = _cli(capsys, "run", tmp_path / "s.toml", "--out", out, "--no-figures")
    assert rc == EXIT_DIVERGED
    warning, error = err.splitlines()
    assert warning.startswith("wmr: warning: controller: sampled loop unstable on the v channel")
    assert warning.endswith("(controller.kp, controller.kd, observer.gamma); running anyway")
    assert error.startswith("wmr: error: diverged at t = ")
    rec = json.loads((out / "metrics.json").read_text())
    assert rec["status"] == "diverged" and rec["predicted"]["stable"] is False
    assert "command_saturation" not in rec  # unlimited motors: no limit to exceed


def test_wmr_render_warns_too(tmp_path, capsys):
    """``wmr render`` runs the scenario as well (on MuJoCo): the same line first."""
    from wmr import render
    from wmr.errors import BackendError

    try:
        render.check_backend()
    except BackendError as exc:
        pytest.skip(f"no off-screen OpenGL here: {exc}")
    (tmp_path / "s.toml").write_text(KP_1E9.replace("duration = 0.2", "duration = 0.1"))
    argv = ["render", tmp_path / "s.toml", "--width", "64", "--height", "48", "--fps", "10"]
    rc, _, err = _cli(capsys, *argv, "--out", tmp_path / "o")
    assert rc in (0, EXIT_DIVERGED)  # bang-bang 1.5 N m on the contact model: either is fair
    assert err.splitlines()[0] == (
        "wmr: warning: controller: sampled loop unstable on the v channel (spectral radius "
        "52.48) and on the omega channel (spectral radius 96.96) at control_dt = 0.001 s "
        "(controller.kp, controller.kd, observer.gamma); running anyway"
    )
