"""Every measured number the documentation prints comes from a committed file that a command
produced (docs/data/*.json: ``wmr bench --json``, ``python scripts/docs_data.py``) through the
``{wmr-num}`` role or the ``{wmr-reproduce}`` directive (docs/_ext), or is checked here against
the code. Nothing here re-measures a speed: the tests compare against the committed files, so
they pass on any machine."""

from __future__ import annotations

import importlib.util
import json
import math
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data"
_spec = importlib.util.spec_from_file_location(
    "wmr_tables", ROOT / "docs" / "_ext" / "wmr_tables.py"
)
tables = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tables)

# the pages a reader sees: the generated ones (the leaderboard, the scenario reference) are
# the code's own output
PAGES = sorted(p for p in (ROOT / "docs").glob("*.md") if p.name != "scenario-reference.md")
PAGES.append(ROOT / "README.md")


def _load(name: str) -> dict:
    return json.loads((DATA / name).read_text(encoding="utf-8"))


def _refs() -> list[tuple[str, str]]:
    return [
        (page.name, ref)
        for page in PAGES
        for ref in tables.numbers_in(page.read_text(encoding="utf-8"))
    ]


def _text(page: str) -> str:
    return (ROOT / "docs" / page).read_text(encoding="utf-8")


def test_the_pages_use_the_role():
    # the pages converted so far; a page losing all its references is a regression
    used = {page for page, _ in _refs()}
    converted = {"paper.md", "physics.md", "many-runs.md", "actuators.md", "controllers.md"}
    assert converted | {"gpu.md"} <= used


@pytest.mark.parametrize(("page", "ref"), _refs())
def test_every_reference_resolves_to_a_number_of_a_committed_file(page, ref):
    source = ref.partition(":")[0]
    assert (DATA / f"{source}.json").is_file(), f"{page}: {ref}"
    tables.number_text(ref)  # raises KeyError for a key the file does not have


@pytest.mark.parametrize(("page", "ref"), _refs())
def test_the_shown_number_is_the_files(page, ref):
    """Recomputed here from the JSON itself, not through the role's code path."""
    path, _, spec = ref.partition("|")
    source, _, keys = path.strip().partition(":")
    value = _load(f"{source}.json")
    for key in keys.split("."):
        value = value[key]
    shown = tables.number_text(ref)
    spec = spec.strip()
    if isinstance(value, str):
        assert shown == value
        return
    assert isinstance(value, (int, float)) and math.isfinite(value), f"{page}: {ref}"
    if spec.startswith("*"):
        factor, _, spec = spec[1:].partition(" ")
        value = value * float(factor)
    percent = spec.endswith("%")
    got = float(shown.rstrip("%").replace(",", "")) / (100 if percent else 1)
    # the shown figure is the value rounded to what the page prints: within half a unit of its
    # last digit (the rounding itself); the 1e-9 slack is for the unit and the parsed decimal
    # being floats, far below any printed digit
    digits = re.sub(r"e[+-]?\d+$", "", shown.rstrip("%").replace(",", ""))
    decimals = len(digits.partition(".")[2])
    exponent = int(shown.split("e")[1]) if "e" in shown else 0
    unit = 10.0 ** (exponent - decimals) * (0.01 if percent else 1)
    assert abs(got - value) <= 0.5 * unit * (1 + 1e-9), f"{page}: {ref} shows {shown}"


@pytest.mark.parametrize("name", ["reproduce.json", "studies.json"])
def test_each_file_names_machine_date_versions_and_command(name):
    data = _load(name)
    machine = data["machine"]
    assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", machine["date"])
    assert {"cpu", "cores", "system", "python", "numpy", "mujoco", "wmr"} <= set(machine)
    assert data["command"].startswith("wmr ")


def test_the_bench_file_names_machine_date_and_versions():
    """``wmr bench --json`` writes its command and wmr's version too (tests/test_bench.py);
    the committed file may predate that, so they are checked only where present."""
    bench = _load("bench.json")
    machine = bench["machine"]
    if "command" in bench:
        assert bench["command"].startswith("wmr bench ") and "wmr" in machine
    assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", machine["date"])
    assert {"cpu", "cores", "python", "numpy", "mujoco"} <= set(machine)


# -- the reproduction (docs/paper.md, docs/physics.md) -------------------------------------


REPRODUCE = _load("reproduce.json")
STUDIES = _load("studies.json")


def test_the_reproduction_file_has_every_preset_on_both_plants():
    from wmr.scenario import presets

    names = (*presets.PAPER_PRESETS, *presets.TUNED_PRESETS)
    assert list(REPRODUCE["runs"]) == list(names)
    for name in names:
        assert set(REPRODUCE["runs"][name]) == {"ideal", "mujoco"}
        completed = [r["status"] == "completed" for r in REPRODUCE["runs"][name].values()]
        assert (name in REPRODUCE["plants"]) == all(completed)


def test_the_reproduction_tables_show_the_files_numbers():
    metrics = tables.reproduce_markdown(REPRODUCE, "metrics")
    rows = [ln for ln in metrics.splitlines()[2:]]
    assert len(rows) == 2 * len(REPRODUCE["runs"])
    for line, (preset, plant, run) in zip(
        rows,
        [(p, q, r) for p, runs in REPRODUCE["runs"].items() for q, r in runs.items()],
        strict=True,
    ):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[:2] == [preset, plant]
        for cell, (_, key) in zip(cells[2:], tables.REPRODUCE_COLUMNS, strict=True):
            if key in run and not (key == "rms_de_v" and run["status"] != "completed"):
                assert cell == tables.number(run[key])
    plants = tables.reproduce_markdown(REPRODUCE, "plants")
    for preset, diff in REPRODUCE["plants"].items():
        row = next(ln for ln in plants.splitlines() if ln.startswith(f"| {preset} |"))
        for _, key in tables.PLANTS_COLUMNS:
            assert f"| {tables.number(diff[key])} |" in row


def test_the_paper_page_prints_no_table_of_its_own():
    text = _text("paper.md")
    runs = sum(len(plants) for plants in REPRODUCE["runs"].values())
    assert f"(both plants, {runs} runs and two videos)" in text
    assert "```{wmr-reproduce} metrics" in text
    # a pasted metrics row: a preset's name in the first cell of a Markdown table
    assert not re.search(r"^\| (paper|tuned)-\w+ \|", text, re.M)


@pytest.mark.parametrize("name", ["tuned-circle", "paper-velocity"])
def test_a_rerun_on_the_ideal_plant_gives_the_files_metrics(name):
    """The runs are deterministic: the ideal plant's run of the file is rerun here. Tolerance:
    the file was written on one machine; another's libm and NumPy may differ in the last bit
    of a step, which 60,000 steps carry into the 1e-12 range of these order-1 quantities.
    rel 1e-6 / abs 1e-9 is far below the page's 4 significant digits (the smallest printed
    value, tuned-circle's 3.8e-7 m, is shown to 2) and far above such rounding."""
    from wmr import loop
    from wmr.analysis import metrics
    from wmr.scenario import presets

    got = metrics.compute(loop.run(presets.get(name), "ideal"))
    want = REPRODUCE["runs"][name]["ideal"]
    shared = [k for k, v in want.items() if isinstance(v, float) and k in got]
    assert len(shared) > 10
    for key in shared:
        assert got[key] == pytest.approx(want[key], rel=1e-6, abs=1e-9), key


# -- numbers checked against the code --------------------------------------------------------


def test_the_paper_pages_closed_forms_are_the_presets():
    """docs/paper.md: the DOB's steady estimation error A w / sqrt(w^2 + gamma^2) and the
    inertia's ripple A / (m w) for paper-velocity's disturbance, as the page prints them."""
    from wmr.scenario import presets

    sc = presets.get("paper-velocity")
    text = _text("paper.md")
    by = {d.channel: d for d in sc.disturbances}
    masses = {"v": sc.robot.target_m_v, "omega": sc.robot.target_m_w}
    for i, (channel, name) in enumerate((("v", "d_v"), ("omega", "d_w"))):
        w = 2 * math.pi * by[channel].frequency_hz
        gamma = sc.observer.gamma[i]
        assert f"(gamma = {gamma:g})" in text
        assert f"{100 * w / math.hypot(w, gamma):.2f} %" in text
        assert f"{by[channel].frequency_hz:g} Hz `{name}`" in text
        assert _sci(by[channel].amplitude / (masses[channel] * w), 3) in text


def _sci(x: float, digits: int) -> str:
    """``x`` as the pages write small numbers: 8.84e-5 (not Python's 8.84e-05 or 0.000884)."""
    return re.sub(r"e([+-])0*(\d)", r"e\1\2", f"{x:.{digits - 1}e}").replace("e+", "e")


def test_the_paper_pages_model_numbers_are_the_presets():
    """docs/paper.md: the paper gains' damping ratio kd / (2 sqrt(kp m)) and the disc of the
    paper's yaw inertia (I = m r^2 / 2)."""
    from wmr.scenario import presets

    sc = presets.get("paper-velocity")
    m_v, m_w = sc.robot.target_m_v, sc.robot.target_m_w
    kp, kd = sc.gains.kp, sc.gains.kd
    zeta = [kd[i] / (2 * math.sqrt(kp[i] * m)) for i, m in enumerate((m_v, m_w))]
    text = _text("paper.md")
    assert f"~{zeta[0]:.2f} (v) and ~{zeta[1]:.2f} (omega)" in text
    assert f"`I = {m_w:g} kg m^2` on a {m_v:g} kg robot" in text
    assert f"radius ~{math.sqrt(2 * m_w / m_v):.2f} m" in text


def test_the_actuator_pages_authority_is_the_robots():
    """docs/actuators.md: the lumped disturbance the 1.5 N m motors can hold, 2 L / r on v and
    2 L R / r on omega."""
    from wmr.scenario import presets

    sc = presets.get("tuned-velocity")
    limit, r, half = sc.actuator.torque_limit, sc.robot.wheel_radius, sc.robot.half_track
    text = _text("actuators.md")
    assert f"`2 L / r` = {2 * limit / r:.0f} N" in text
    assert f"`2 L R / r` = {2 * limit * half / r:.2g} N m on omega for L = {limit:g} N m" in text


def test_the_ramp_leaves_the_traction_limit_when_the_page_says():
    """docs/paper.md: v omega = 0.5 t^2 exceeds mu g at t = sqrt(2 mu g)."""
    from wmr.scenario import presets

    sc = presets.get("paper-ramp")
    assert sc.reference.v_rate * sc.reference.omega_rate == 0.5
    mu = sc.robot.wheel_friction
    assert f"(mu = {mu:g})" in _text("paper.md")
    assert f"t = sqrt(2 g) = {math.sqrt(2 * mu * 9.81):.1f} s" in _text("paper.md")


def test_the_many_runs_page_says_what_the_bench_file_shows():
    """docs/many-runs.md states that the MuJoCo batch misses its target on the machine of
    bench.json: the statement must follow the file (rewrite it when a new file meets it)."""
    bench = _load("bench.json")
    missed = all(
        bench[f"batch_mujoco_{n}_thread_ratio_to_raw"] < bench["batch_mujoco_ratio_target"]
        for n in (1, 2)
    )
    assert missed == ("The MuJoCo target is not met" in _text("many-runs.md"))


# -- the pages' words about the files' numbers: a regenerated file that contradicts them fails


def test_the_paper_pages_outcomes_are_the_files():
    runs = REPRODUCE["runs"]
    ramp = runs["paper-ramp"]["mujoco"]
    assert ramp["status"] == "diverged" and ramp["cause"].startswith("tipped over")
    assert runs["paper-ramp"]["ideal"]["status"] == "completed"
    assert runs["tuned-ramp"]["mujoco"]["status"] == "completed"  # "slides out but completes"
    # "its commands held at the motors' limit", "eq. 22 demanding up to" more than that
    tuned = runs["tuned-ramp"]["mujoco"]
    assert tuned["max_abs_tau_r"] == pytest.approx(1.5, abs=1e-12)  # float of the clip itself
    assert tuned["max_abs_tau_r_demand"] > tuned["max_abs_tau_r"]
    # "the tuned presets settle in a few seconds": the circle ends far closer than the paper's
    assert runs["tuned-circle"]["mujoco"]["final_pos_error"] < 0.01
    assert runs["paper-circle"]["ideal"]["final_pos_error"] > 0.1


def test_no_reproduction_run_is_flagged_for_its_command():
    """docs/scenarios.md: no run of wmr reproduce asks for over 10x its limit long enough to be
    flagged (the runs with a finite limit carry command_saturation)."""
    checked = [
        run["command_saturation"]
        for plants in REPRODUCE["runs"].values()
        for run in plants.values()
        if "command_saturation" in run
    ]
    assert checked and not any(c["flagged"] for c in checked)
    assert "no run of `wmr reproduce` is flagged" in _text("scenarios.md")


def test_the_study_frequencies_the_pages_name_are_the_files_keys():
    """A key of studies.json is a frequency with its point as an underscore (scripts/
    docs_data.py); the page names it beside the reference."""
    for page in ("paper.md", "physics.md"):
        text = _text(page)
        for ref in tables.numbers_in(text):
            key = ref.partition("|")[0].rsplit(".", 1)[1]
            if ".dob_over_none_v." in ref:
                assert f"{key.replace('_', '.')} " in text.replace("Hz", " Hz"), (page, ref)


def test_the_rejection_pages_claims_are_the_files():
    rejection = STUDIES["rejection"]
    for plant in ("ideal", "mujoco"):
        ratio = rejection[plant]["dob_over_none_v"]
        # "at its 10-20 Hz nothing is rejected": the DOB's ripple within 5 % of no observer's
        assert ratio["15_8"] > 0.95
        # the DOB rejects slow disturbances (0.05 Hz: a ripple far below no observer's)
        assert ratio["0_05"] < 0.05
        # "TDE rejects at every frequency"
        assert max(rejection[plant]["tde_over_none_v"].values()) < 1.0


def test_the_saturation_pages_claims_are_the_files():
    saturation = STUDIES["saturation"]
    for plant in ("ideal", "mujoco"):
        for variant in (
            "conditional_scale",
            "back-calculation_scale",
            "back-calculation_per-wheel",
        ):
            # "the aware variants converge at every speed"
            assert saturation[plant][variant]["first_failed_v_r"] is None, (plant, variant)
        # eq. 22 as it is fails, and only above the clip onset
        assert saturation[plant]["none_scale"]["first_failed_v_r"] > saturation["clip_onset_v_r"]
        # "below the clip onset every variant gives the same run"
        below = [
            k
            for k in saturation[plant]["none_scale"]["peak_demand"]
            if float(k.replace("_", ".")) < saturation["clip_onset_v_r"]
        ]
        assert below
        for k in below:
            demands = {v["peak_demand"][k] for v in saturation[plant].values()}
            assert len(demands) == 1, (plant, k, demands)
    presets = saturation["paper_presets"]
    # paper-velocity and paper-ramp never above the motors' limit; paper-circle above it
    assert presets["paper-velocity"]["time_over_limit"] == 0.0
    assert presets["paper-ramp"]["time_over_limit"] == 0.0
    assert presets["paper-circle"]["time_over_limit"] > 0.0


def test_the_physics_pages_tolerances_are_the_tests():
    """docs/physics.md quotes the agreement tests' bounds, not their measurements."""
    source = (ROOT / "tests" / "test_mujoco_plant.py").read_text(encoding="utf-8")
    for bound in ("< 5e-3", "< 3e-4", "< 3e-3", "< 2e-4", "< 0.05"):
        assert bound in source
    text = _text("physics.md")
    assert "agree within 5e-3 m/s and 3e-4 rad/s" in text
    assert "3e-4 m/s and 2e-4 rad/s afterwards" in text
    # "paper-circle asks for more than the robot's 1.5 N m motors"
    assert REPRODUCE["runs"]["paper-circle"]["ideal"]["max_abs_tau_r"] > 1.5


def test_the_many_runs_pages_signal_counts_are_the_batchs():
    """docs/many-runs.md "Memory": the signals a kept run records, and what 60 s at 1 kHz of
    them weighs (float64 samples, t = 0 included)."""
    from dataclasses import replace

    import wmr.batch
    from wmr.scenario import presets

    def count(name, plant, **noise):
        sc = presets.get(name).with_duration(0.01)
        if noise:
            sc = replace(sc, noise=replace(sc.noise, **noise))
        return len(wmr.batch.run([sc], plant, keep_traces=[0]).traces[0].names)

    base = count("paper-velocity", "ideal")
    extra = (
        count("paper-circle", "ideal") - base,
        count("paper-velocity", "ideal", v=1e-3) - base,
        count("paper-velocity", "mujoco") - base,
    )
    text = " ".join(_text("many-runs.md").split())
    assert (
        f"{base} signals in velocity mode on the ideal plant (+{extra[0]} in trajectory mode, "
        f"+{extra[1]} with noise, +{extra[2]} on MuJoCo), "
        f"{base * 60001 * 8 / 1e6:.1f} MB for 60 s at 1 kHz"
    ) in text


def test_the_development_pages_smoke_run_is_the_scripts():
    """docs/development.md: what ``scripts/mutation.py --smoke`` draws."""
    spec = importlib.util.spec_from_file_location("mutation", ROOT / "scripts" / "mutation.py")
    mutation = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mutation)
    smoke = mutation.SMOKE
    text = " ".join(_text("development.md").split())
    assert (
        f"{smoke['sample']} mutants of `{smoke['module']}` drawn with seed {smoke['seed']}"
    ) in text


def test_the_readmes_robot_is_the_models():
    """README.md: the MJCF robot's radius, track and reduced inertias (the presets' robot)."""
    from wmr.scenario import presets

    robot = presets.get("paper-velocity").robot
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    assert (
        f"(r = {robot.wheel_radius:g} m, 2R = {2 * robot.half_track:.3f} m, "
        f"m_v = {robot.target_m_v:g} kg, m_w = {robot.target_m_w:g} kg m^2,"
    ) in text


def test_the_identification_pages_bounds_are_the_tests():
    """docs/identification.md quotes the identification tests' bounds."""
    reduced = (ROOT / "tests" / "test_identify.py").read_text(encoding="utf-8")
    mjcf = (ROOT / "tests" / "test_identify_mjcf.py").read_text(encoding="utf-8")
    assert "rel=1e-12" in reduced and "33 <= cover" in reduced and "rel=0.01" in reduced
    assert "rel=1e-9" in mjcf and "pytest.approx(2.0, rel=1e-3)" in mjcf
    text = " ".join(_text("identification.md").split())
    assert "the test asks for 1e-12 relative" in text
    assert "asks for 33-40 covered: Binomial(40, 0.95)" in text
    assert "within 1 % of the compiled model's reduced inertia" in text
    assert "to 1e-9 relative and a 2 kg payload to 0.1 %" in text


def test_the_physics_pages_reading_of_the_plant_table_is_the_files():
    """docs/physics.md: "the contact robot behaves like the ideal model to the order of 1e-3 m/s
    (1e-2 m/s on the lightly damped paper-circle)"; on the ramps the plants part."""
    plants = REPRODUCE["plants"]
    for preset in ("paper-velocity", "tuned-velocity", "tuned-circle"):
        assert plants[preset]["max_abs_dv"] < 5e-3, preset  # order 1e-3: below half of 1e-2
    assert plants["paper-circle"]["max_abs_dv"] < 5e-2  # order 1e-2
    assert plants["tuned-ramp"]["max_abs_dv"] > 1.0  # slides out
    assert "paper-ramp" not in plants  # tips over on MuJoCo: no difference to take


def test_the_scenarios_pages_preset_table_is_the_presets():
    """docs/scenarios.md "Presets": each row's duration, observer bandwidth, torque limit and
    anti-windup are the preset's (the table is written by hand: the constants, not results)."""
    from wmr.scenario import presets

    names = (*presets.PAPER_PRESETS, *presets.TUNED_PRESETS)
    table = re.finditer(r"^\| `([\w-]+)` \|(.*)\|$", _text("scenarios.md"), re.M)
    rows = {m[1]: [c.strip() for c in m[2].split("|")] for m in table if m[1] in names}
    assert set(rows) == set(names)
    for name, cells in rows.items():
        sc = presets.get(name)
        observer, actuator, anti_windup, duration = cells[3], cells[4], cells[5], cells[6]
        assert duration == f"{sc.duration:g} s", name
        assert anti_windup.split()[0] == sc.controller.anti_windup, name
        if math.isinf(sc.actuator.torque_limit):
            assert actuator == "unlimited torque source", name
        else:
            assert actuator == f"torque source, {sc.actuator.torque_limit:g} N m", name
        if observer != "as above":
            assert f"gamma = {sc.observer.gamma[0]:g}" in observer, name


def test_the_controllers_page_says_whether_the_batch_form_meets_its_target():
    """docs/controllers.md says the plug-in batch form's target is not met, as long as
    bench.json shows it missed (rewrite the sentence when a new file meets it)."""
    bench = _load("bench.json")
    missed = bench["batch_plugin_speedup"] < bench["batch_plugin_speedup_target"]
    assert missed == ("(target 5, not met here)" in _text("controllers.md"))
    assert bench["batch_plugin_speedup_target"] == 5.0
