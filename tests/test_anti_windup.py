"""The saturation-aware paper controller (:mod:`wmr.control.anti_windup`) driven step by step,
without a plant (the harness of tests/test_paper_controller.py: dyadic robot, gains and period, so
most closed forms below hold exactly).

The actuator is applied by hand: ``tau_*_applied`` of the next measurement is what the
actuator's ``drive`` delivers for the command (or any torque a test wants the plant to have
applied). docs/design.md "Saturation and the observer", with its back-calculation sign corrected as
the module says:
eq. 22's integral action is ``-kp e``, so ``e`` must *grow* when the demand exceeds what was
applied, ``e+ = e + de + dt (tau - tau_a) / (kp T_t)``; the tests check that this pulls the
demand back toward the achievable command.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_paper_controller import DT, KD, KP, ROBOT, Driver, scenario, velocity_rows, wheels

from wmr.actuators import DC_MOTOR, ActuatorSpec
from wmr.control.anti_windup import DEMAND_SIGNALS, bleed_gain, fit
from wmr.scenario.params import PAPER_ROBOT, Gains

LIMIT = 0.5  # [N m] per wheel
MOTOR = ActuatorSpec(torque_limit=LIMIT)
VARIANTS = [(aw, al) for aw in ("conditional", "back-calculation") for al in ("scale", "per-wheel")]
R_, r_ = ROBOT.R, ROBOT.r


def actuated(act):
    """``apply`` for the Driver: the actuator's drive at the measured wheel speeds."""

    def apply(t_r, t_l, m):
        _, _, a_r, a_l = act.drive(t_r, t_l, m.wheel_speed_r, m.wheel_speed_l)
        return a_r, a_l

    return apply


def aware(anti_windup="back-calculation", allocation="scale", actuator=MOTOR, n=16, **kw):
    act = actuator.build() if actuator is not None else None
    apply = kw.pop("apply", None) or (act and actuated(act))
    sc = scenario(observer=kw.pop("observer", "none"), anti_windup=anti_windup,
                  allocation=allocation, actuator=actuator or ActuatorSpec(), **kw)  # fmt: skip
    return Driver(sc, n=n, actuator=act, apply=apply)


def channel_applied(d):
    """The channel forces the actuators applied over each step: ``tau_v,a = (tau_r,a +
    tau_l,a) / r``, ``tau_w,a = R (tau_r,a - tau_l,a) / r``."""
    out = np.array(d.out)
    ta = [d.apply(t_r, t_l, d.m) for t_r, t_l in out]  # the torque source: no speed needed
    ta = np.array(ta)
    return (ta[:, 0] + ta[:, 1]) / r_, (ta[:, 0] - ta[:, 1]) * R_ / r_


def big_rows(n=8):
    """Errors large enough that eq. 22 asks more than the limit (0.5 N m) of a wheel on every
    step (without an observer: of both wheels but on step 6, where the left wheel's is ~0)."""
    vs = [-10.0, -3.0, -12.0, 1.0, -16.0, 4.0, -6.0, -18.0][:n]
    ws = [4.0, 9.0, -2.0, -8.0, -1.0, 10.0, -3.0, -3.5][:n]
    return [
        dict(v=v, omega=w, v_d=2.0, omega_d=1.0, v_d_rate=0.0, omega_d_rate=0.0,
             wheel_speed_r=0.0, wheel_speed_l=0.0)
        for v, w in zip(vs, ws, strict=True)
    ]  # fmt: skip


# --- the pieces: bleed gain and fit ---------------------------------------------------------------


def test_bleed_gain_is_one_over_kd_or_one_over_kp_dt_and_zero_without_integral_action():
    """1 / (kp T_t) with T_t = max(kd / kp, dt): 1 / kd for the usual gains, 1 / (kp dt) once
    kd / kp < dt, 0 for kp = 0 (no integral action to bleed), whatever kd."""
    assert bleed_gain(32.0, 4.0, DT) == 0.25
    assert bleed_gain(32.0, 0.0, DT) == 32.0  # 1 / (32 / 1024)
    assert bleed_gain(32.0, 2.0**-6, DT) == 32.0  # kd / kp = 2^-11 < dt = 2^-10
    assert bleed_gain(32.0, 2.0**-4, DT) == 16.0  # kd / kp = 2^-9 > dt: 1 / kd
    assert bleed_gain(0.5, 4.0, DT) == 0.25  # a small kp still has integral action
    assert bleed_gain(0.0, 4.0, DT) == 0.0
    assert bleed_gain(0.0, 0.0, DT) == 0.0


def test_fit_scale_keeps_the_ratio_and_puts_the_most_limited_wheel_on_its_bound():
    lim = (-1.5, 1.5, -1.5, 1.5)
    assert fit(3.0, 1.5, *lim, scale=True) == (1.5, 0.75)  # factor 1/2 on both
    assert fit(-3.0, 1.0, *lim, scale=True) == (-1.5, 0.5)  # the low bound: lo / t
    assert fit(1.0, -6.0, *lim, scale=True) == (0.25, -1.5)  # the left wheel limits
    assert fit(3.0, -6.0, *lim, scale=True) == (0.75, -1.5)  # the smaller factor of the two
    assert fit(-6.0, 3.0, *lim, scale=True) == (-1.5, 0.75)
    assert fit(0.5, -0.25, *lim, scale=True) == (0.5, -0.25)  # within: as it is
    # a ratio kept in general (not only for dyadic inputs): to rounding, 1e-15 relative
    t_r, t_l = fit(2.3, -1.7, -1.1, 0.9, -0.7, 1.3, scale=True)
    assert t_r == pytest.approx(0.9, rel=1e-15) and t_r / t_l == pytest.approx(
        2.3 / -1.7, rel=1e-15
    )
    # per-wheel bounds of their own: both factors from each wheel's own bound
    assert fit(2.0, -2.0, -4.0, 1.0, -0.5, 4.0, scale=True) == (0.5, -0.5)
    assert fit(-2.0, 2.0, -1.0, 4.0, -4.0, 0.5, scale=True) == (-0.5, 0.5)


def test_fit_per_wheel_clips_each_wheel_alone():
    assert fit(3.0, 1.0, -1.5, 1.5, -1.5, 1.5, scale=False) == (1.5, 1.0)
    assert fit(-3.0, 6.0, -1.5, 1.5, -1.0, 2.0, scale=False) == (-1.5, 2.0)
    assert fit(0.25, -0.5, -1.0, 0.5, -0.25, 1.0, scale=False) == (0.25, -0.25)
    assert fit(0.25, -0.5, -1.0, 1.0, -1.0, 1.0, scale=False) == (0.25, -0.5)


@pytest.mark.parametrize("scale", [True, False])
def test_fit_leaves_a_range_that_excludes_zero_out_of_the_common_factor(scale):
    """A wheel whose range excludes zero (or ends at it) can only be clipped: no factor in
    (0, 1] reaches it, and a factor of 0 would take the other wheel's torque too."""
    assert fit(1.0, 1.0, -3.0, -0.5, -1.5, 1.5, scale) == (-0.5, 1.0)  # hi < 0
    assert fit(-1.0, 1.0, 0.5, 3.0, -1.5, 1.5, scale) == (0.5, 1.0)  # lo > 0
    assert fit(-1.0, 1.0, 0.0, 3.0, -1.5, 1.5, scale) == (0.0, 1.0)  # lo = 0
    assert fit(1.0, 1.0, -3.0, 0.0, -1.5, 1.5, scale) == (0.0, 1.0)  # hi = 0
    assert fit(1.0, 1.0, -1.5, 1.5, -3.0, -0.5, scale) == (1.0, -0.5)  # the left wheel
    assert fit(1.0, -1.0, -1.5, 1.5, 0.0, 3.0, scale) == (1.0, 0.0)


def test_fit_scale_still_scales_a_wheel_whose_range_excludes_zero_by_the_others_factor():
    """The factor comes from the other wheel; the wheel inside its zero-excluding range is
    multiplied by it too (the ratio kept) while that stays in its range, else clipped."""
    assert fit(-2.0, 3.0, -3.0, -0.5, -1.5, 1.5, True) == (-1.0, 1.5)  # factor 1/2 on both
    assert fit(3.0, -2.0, -1.5, 1.5, -3.0, -0.5, True) == (1.5, -1.0)
    assert fit(-2.0, 6.0, -3.0, -0.5, -1.5, 1.5, True) == (-0.5, 1.5)  # -0.5 after 1/4: clipped
    assert fit(-2.0, 3.0, -3.0, -0.5, -1.5, 1.5, False) == (-2.0, 1.5)


# --- the aware controller -----------------------------------------------------------------------


@pytest.mark.parametrize("anti_windup, allocation", VARIANTS)
@pytest.mark.parametrize("observer", ["dob", "tde"])
def test_a_limit_that_never_binds_gives_eq_22_bit_for_bit(anti_windup, allocation, observer):
    """Demand inside the limits every step (or no actuator model at all): the aware variants
    send eq. 22's torques and record the same signals as anti_windup = "none", bit for bit,
    and their demand signals are the command."""
    wide = ActuatorSpec(torque_limit=1e4)
    ref = Driver(scenario(observer=observer), actuator=wide.build())
    rows = velocity_rows(8)
    for row in rows:
        ref.step(**row)
    assert max(abs(t) for pair in ref.out for t in pair) < 1e4  # it never binds
    for actuator in (wide, None):
        d = aware(anti_windup, allocation, actuator, observer=observer)
        for row in rows:
            d.step(**row)
        assert d.out == ref.out
        assert all(np.array_equal(d[s], ref[s]) for s in ref.ctl.signals)
        assert list(d["tau_r_demand"]) == [t[0] for t in d.out]
        assert list(d["tau_l_demand"]) == [t[1] for t in d.out]
    # no actuator model: a demand of many times any limit is sent as it is
    d = aware(anti_windup, allocation, None, observer=observer)
    ref = Driver(scenario(observer=observer))
    for row in big_rows():
        assert d.step(**row) == ref.step(**row)
    assert max(abs(t) for pair in d.out for t in pair) > 4 * LIMIT


@pytest.mark.parametrize("anti_windup, allocation", VARIANTS)
@pytest.mark.parametrize(
    "row", [dict(v=2.5, omega=1.75), dict(v=1.5, omega=1.75), dict(v=2.5, omega=0.25),
            dict(v=1.5, omega=0.25)],
    ids=["r-low", "l-high", "l-low", "r-high"],
)  # fmt: skip
def test_a_demand_exactly_on_the_bound_is_not_limited(row, anti_windup, allocation):
    """The limit is set to the paper robot's first demand of one wheel (the other's is
    smaller), so that demand lies exactly on a bound: it is sent as it is and the step counts
    as unlimited, so the next step's demand is eq. 22's bit for bit (a limited step would feed
    the observer (tau_r + tau_l) / r, which rounds differently from tau_v)."""
    rows = velocity_rows(2)
    rows[0] = {**rows[0], **row, "wheel_speed_r": 0.0, "wheel_speed_l": 0.0}
    probe = Driver(scenario(observer="dob"), robot=PAPER_ROBOT)
    probe.step(**rows[0])
    limit = max(abs(t) for t in probe.out[0])
    spec = ActuatorSpec(torque_limit=limit)
    ref = Driver(scenario(observer="dob"), robot=PAPER_ROBOT, actuator=spec.build())
    d = Driver(
        scenario(observer="dob", anti_windup=anti_windup, allocation=allocation),
        robot=PAPER_ROBOT,
        actuator=spec.build(),
        apply=actuated(spec.build()),
    )
    for r in rows:
        ref.step(**r)
        d.step(**r)
    assert d.out[0] == ref.out[0] and max(abs(t) for t in d.out[0]) == limit
    assert all(np.array_equal(d[s], ref[s]) for s in ref.ctl.signals)
    assert (d["tau_r_demand"][1], d["tau_l_demand"][1]) == ref.out[1]


@pytest.mark.parametrize("anti_windup", ["conditional", "back-calculation"])
def test_scale_sends_the_demand_times_one_factor_with_the_larger_wheel_on_the_limit(anti_windup):
    d = aware(anti_windup, "scale")
    for row in big_rows():
        d.step(**row)
    dem = np.array([d["tau_r_demand"], d["tau_l_demand"]])
    cmd = np.array(d.out).T
    assert np.all(np.max(np.abs(dem), axis=0) > LIMIT)  # limited every step
    s = cmd / dem
    # the common factor, to the rounding of one product and one division: 1e-15 relative
    assert np.allclose(s[0], s[1], rtol=1e-15, atol=0.0)
    assert np.all((s > 0.0) & (s < 1.0))
    # the larger wheel on the limit, to the rounding of t (hi / t): 1 ulp
    assert np.allclose(np.max(np.abs(cmd), axis=0), LIMIT, rtol=2**-52, atol=0.0)
    for k in range(cmd.shape[1]):  # exactly fit()'s answer
        assert tuple(cmd[:, k]) == fit(*dem[:, k], -LIMIT, LIMIT, -LIMIT, LIMIT, True)


@pytest.mark.parametrize("anti_windup", ["conditional", "back-calculation"])
def test_per_wheel_clips_each_wheel_of_the_demand(anti_windup):
    d = aware(anti_windup, "per-wheel")
    for row in big_rows():
        d.step(**row)
    dem = np.array([d["tau_r_demand"], d["tau_l_demand"]])
    cmd = np.array(d.out).T
    assert np.array_equal(cmd, np.clip(dem, -LIMIT, LIMIT))
    assert np.any(np.abs(dem[0]) < LIMIT) or np.any(np.abs(dem[1]) < LIMIT)  # one wheel free
    assert np.any(np.abs(dem) > LIMIT)


def test_demand_signals_are_eq_22s_wheel_torques():
    d = aware("conditional", "per-wheel", observer="dob")
    for row in big_rows():
        d.step(**row)
    assert d.ctl.signals[-2:] == DEMAND_SIGNALS == ("tau_r_demand", "tau_l_demand")
    want = [wheels(v, w) for v, w in zip(d["tau_v"], d["tau_w"], strict=True)]
    assert list(zip(d["tau_r_demand"], d["tau_l_demand"], strict=True)) == want


@pytest.mark.parametrize("anti_windup, allocation", VARIANTS)
def test_the_observer_is_fed_the_channel_forces_applied(anti_windup, allocation):
    """Time-delay estimation shows what each update was fed: delta_hat_k = tau_{k-1} -
    m (e'_k - e'_{k-1}) / dt with tau_{k-1} the channel force the actuators applied over step
    k-1, (tau_r,a + tau_l,a) / r and R (tau_r,a - tau_l,a) / r, not eq. 22's demand."""
    d = aware(anti_windup, allocation, observer="tde")
    for row in big_rows():
        d.step(**row)
    fa = channel_applied(d)
    for i, ch in enumerate(("v", "w")):
        de, dh = d[f"de_{ch}"], d[f"delta_hat_{ch}"]
        want = fa[i][:-1] - ROBOT.inertia[i] * (de[1:] - de[:-1]) / DT
        assert np.array_equal(dh[1:], want), ch
        assert np.all(fa[i][:-1] != d[f"tau_{ch}"][:-1]), ch  # the demand differs: it matters


@pytest.mark.parametrize("anti_windup", ["conditional", "back-calculation"])
def test_a_torque_the_plant_did_not_apply_is_taken_as_limited(anti_windup):
    """The command fits the limits but the plant applied half of it (another actuator than
    the model): the observer gets what was applied and the integral rule runs, as after a
    limited step. Back-calculation's bleed and conditional's freeze both show in e."""
    half = lambda t_r, t_l, m: (0.5 * t_r, 0.5 * t_l)  # noqa: E731
    d = aware(anti_windup, actuator=ActuatorSpec(torque_limit=1e7), observer="tde", apply=half)
    rows = big_rows(4)
    for row in rows:
        d.step(**row)
    fa = channel_applied(d)
    assert np.all(np.abs(np.array(d.out)) < 1e7)  # never limited by the model
    de, dh = d["de_v"], d["delta_hat_v"]
    assert np.array_equal(dh[1:], fa[0][:-1] - ROBOT.m_v * (de[1:] - de[:-1]) / DT)
    inc = 0.5 * DT * (de[1:] + de[:-1])
    x = (d["tau_v"] - fa[0])[:-1]
    if anti_windup == "back-calculation":
        want = inc + DT * x / KD[0]
    else:
        want = np.where(x * inc < 0.0, 0.0, inc)
    assert np.array_equal(np.diff(d["e_v"]), want)
    assert not np.array_equal(want, inc)  # the rule changed e


@pytest.mark.parametrize("anti_windup, allocation", VARIANTS)
def test_integral_rule_over_limited_steps(anti_windup, allocation):
    """Per channel, over a limited step (tau the demand, tau_a the force applied, de the
    trapezoid increment): back-calculation adds dt (tau - tau_a) / kd to it (T_t = kd / kp);
    conditional drops it when (tau - tau_a) de < 0 (it would push the demand further out)."""
    d = aware(anti_windup, allocation, observer="dob")
    for row in big_rows():
        d.step(**row)
    fa = channel_applied(d)
    dropped = 0
    for i, ch in enumerate(("v", "w")):
        e, de, tau = d[f"e_{ch}"], d[f"de_{ch}"], d[f"tau_{ch}"]
        inc = 0.5 * DT * (de[:-1] + de[1:])
        x = (tau - fa[i])[:-1]
        if anti_windup == "back-calculation":
            want = inc + DT * x * (1.0 / KD[i])
        else:
            want = np.where(x * inc < 0.0, 0.0, inc)
            dropped += np.count_nonzero(x * inc < 0.0)
        # e of ~1e-2 and increments of ~1e-3: the rounding of the running sum, 1e-15 absolute
        assert np.max(np.abs(np.diff(e) - want)) < 1e-15, ch
        assert np.all(x != 0.0)
    if anti_windup == "conditional":
        assert 0 < dropped < 14  # some dropped, some kept


def test_conditional_keeps_the_increment_of_a_channel_whose_demand_was_met():
    """A pure turn at t = 0 (e'_v = 0: tau_v = 0) saturates the wheels in opposite directions:
    the applied tau_v,a = 0 = tau_v, nothing to wind up on v, so its next increment is kept
    (x = 0 is not "further past the limit"); the same for omega on a pure forward demand."""
    for row0, ch in (
        (dict(v=2.0, omega=5.0), "v"),
        (dict(v=-6.0, omega=1.0), "w"),
    ):
        for allocation in ("scale", "per-wheel"):
            d = aware("conditional", allocation)
            base = dict(v_d=2.0, omega_d=1.0, v_d_rate=0.0, omega_d_rate=0.0)
            d.step(**row0, **base, wheel_speed_r=0.0, wheel_speed_l=0.0)
            assert max(abs(t) for t in d.out[0]) == LIMIT  # limited
            d.step(v=2.5, omega=1.5, **base)  # e' = 0.5 on both
            assert d[f"tau_{ch}"][0] == 0.0
            de0 = {"v": 0.0, "w": 0.0}[ch]
            assert d[f"e_{ch}"][1] == 0.5 * DT * (de0 + 0.5)


@pytest.mark.parametrize("allocation", ["scale", "per-wheel"])
def test_conditional_integrates_an_error_that_turns_back(allocation):
    """While limited, an error e' that reverses (and grows) moves the demand back toward the
    limit: each such increment is kept, on both channels, and a zero increment (e'_k =
    -e'_{k-1}) leaves e as it is. Without an observer the demand's sign is -e'_{k-1}'s, the
    increment's e'_k's: (tau - tau_a) de > 0 on every step here."""
    dv = [-16.0, 16.0, -24.0, 40.0, -64.0, 96.0]
    dw = [3.0, -3.0, 5.0, -9.0, 15.0, -25.0]
    d = aware("conditional", allocation)
    for a, b in zip(dv, dw, strict=True):
        d.step(v=2.0 + a, omega=1.0 + b, v_d=2.0, omega_d=1.0, v_d_rate=0.0, omega_d_rate=0.0,
               wheel_speed_r=0.0, wheel_speed_l=0.0)  # fmt: skip
    dem = np.maximum(np.abs(d["tau_r_demand"]), np.abs(d["tau_l_demand"]))
    assert np.all(dem > LIMIT)  # limited every step
    for ch, de in (("v", dv), ("w", dw)):
        inc = [0.5 * DT * (p + q) for p, q in zip(de[:-1], de[1:], strict=True)]
        assert inc[0] == 0.0
        assert list(d[f"e_{ch}"]) == [0.0, *np.cumsum(inc)]  # dyadic: exact
        assert np.all(np.diff(d[f"e_{ch}"])[1:] != 0.0)


def test_back_calculation_puts_the_demand_back_on_the_limit_in_one_step_when_kd_is_0():
    """kd = 0: T_t = dt, the bleed gain 1 / (kp dt), and without an observer tau = -kp e, so
    after a limited step tau_{k+1} = tau_a,k - kp de_k: the force applied, moved only by this
    step's own increment. Exact here (dyadic)."""
    d = aware("back-calculation", "scale", n=40, gains=Gains(KP, (0.0, 0.0)))
    rows = [dict(v=-62.0, omega=1.0, v_d=2.0, omega_d=1.0, v_d_rate=0.0, omega_d_rate=0.0,
                 wheel_speed_r=0.0, wheel_speed_l=0.0)] * 40  # fmt: skip
    for row in rows:
        d.step(**row)
    fa = channel_applied(d)
    lim = np.array([max(abs(a), abs(b)) for a, b in d.out]) == LIMIT
    dem = np.maximum(np.abs(d["tau_r_demand"]), np.abs(d["tau_l_demand"]))
    assert dem[0] == 0.0 and dem[-1] > LIMIT  # e = -64 t winds the demand up, to the limit
    k = np.flatnonzero(lim)
    assert len(k) > 5 and k[-1] == len(rows) - 1
    inc = 0.5 * DT * (-64.0 - 64.0)
    assert np.array_equal(d["tau_v"][k[:-1] + 1], fa[0][k[:-1]] - KP[0] * inc)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_back_calculation_unwinds_the_demand_toward_the_achievable_command(sign):
    """The sign of the bleed, through behaviour. A constant error e' = -+8 m/s keeps both wheels
    on their limit (tau_v,a = +-16 N). Eq. 22 with a plain integral ("none") winds the demand
    up without bound, by kp dt |e'| = 0.25 N a step. Back-calculation's e grows with the
    excess y = tau - tau_a, so -kp e pulls the demand back: tau+ = tau - kp dt e' - (kp dt /
    kd) y, and y settles at -kd e' (the PD part: +-32 N) from its start of +-16 N, monotonically,
    never past it. (The textbook sign, e+ = e + dt (tau_a - tau) / (kp T_t), runs away.)"""
    de = -8.0 * sign
    row = dict(v=2.0 + de, omega=1.0, v_d=2.0, omega_d=1.0, v_d_rate=0.0, omega_d_rate=0.0,
               wheel_speed_r=0.0, wheel_speed_l=0.0)  # fmt: skip
    n = 1500
    d = aware("back-calculation", "scale", n=n)
    plain = Driver(scenario(), n=n, actuator=MOTOR.build(), apply=actuated(MOTOR.build()))
    for _ in range(n):
        d.step(**row)
        plain.step(**row)
    # on the limit every step, to the rounding of fit's t (hi / t): 1 ulp
    assert np.allclose(np.array(d.out), sign * LIMIT, rtol=2**-52, atol=0.0)
    fa_v = channel_applied(d)[0]
    tau = d["tau_v"]
    y = tau - fa_v
    kp, kd = KP[0], KD[0]
    # the recurrence, from e+ = e + dt e' + dt y / kd: 1e-12 absolute is the rounding of ~50 N
    assert np.max(np.abs(tau[1:] - (tau[:-1] - kp * DT * de - kp * DT / kd * y[:-1]))) < 1e-12
    assert sign * y[0] == 16.0  # -kd e' = 32 N demanded, 16 N applied
    fixed = -kd * de
    assert np.all(sign * np.diff(y) > 0.0) and np.all(sign * (fixed - y) > 0.0)
    # 16 N (1 - kp dt / kd)^1499 = 16 N (1 - 2^-7)^1499 ~ 1.3e-4 N left
    assert abs(y[-1] - fixed) < 2e-4
    # the plain integral: 0.25 N more every step, without bound
    y_plain = plain["tau_v"] - channel_applied(plain)[0]
    assert np.allclose(np.diff(y_plain), -kp * DT * de, rtol=1e-9, atol=0.0)  # 1e-9: ~1e3 N sums
    assert sign * y_plain[-1] > 370.0


def test_the_dc_motors_range_at_each_wheels_measured_speed():
    """The range of each wheel at its own measured speed (a DC motor's shrinks toward the
    no-load speed): per-wheel clips each demand into it; scale uses one factor for both."""
    act = DC_MOTOR.build()
    speeds = dict(wheel_speed_r=79.0, wheel_speed_l=-40.0)
    lo_r, hi_r = act.torque_range(79.0)
    lo_l, hi_l = act.torque_range(-40.0)
    assert (lo_r, hi_r) != (lo_l, hi_l) and 0.0 < hi_r < 0.1
    for allocation, scale in (("per-wheel", False), ("scale", True)):
        d = aware("back-calculation", allocation, DC_MOTOR)
        for row in big_rows(4):
            d.step(**{**row, **speeds})
        dem = list(zip(d["tau_r_demand"], d["tau_l_demand"], strict=True))
        assert d.out == [fit(t_r, t_l, lo_r, hi_r, lo_l, hi_l, scale) for t_r, t_l in dem]
        assert any(t_r > hi_r for t_r, _ in dem)
    # a wheel past the no-load speed (range excludes zero) is clipped alone under scale
    d = aware("back-calculation", "scale", DC_MOTOR)
    d.step(**{**big_rows(1)[0], "wheel_speed_r": 85.0, "wheel_speed_l": 0.0})
    lo, hi = act.torque_range(85.0)
    dem = (d["tau_r_demand"][0], d["tau_l_demand"][0])
    assert hi < 0.0 < dem[0] and d.out[0][0] == hi  # it can only brake: clipped to hi
    assert d.out[0] == fit(*dem, lo, hi, *act.torque_range(0.0), True)
    assert d.out[0][1] == max(-1.5, min(1.5, dem[1]))  # the other wheel: its own limit only


def test_the_torque_sources_limits_apply_at_any_measured_speed():
    """The torque source's range does not depend on speed: the same commands at rest and at
    a wheel speed no DC motor could reach."""
    out = []
    for w in (0.0, 1e6):
        d = aware("conditional", "per-wheel")
        for row in big_rows(3):
            d.step(**{**row, "wheel_speed_r": w, "wheel_speed_l": -w})
        out.append(d.out)
    assert out[0] == out[1] and max(abs(t) for pair in out[0] for t in pair) == LIMIT
