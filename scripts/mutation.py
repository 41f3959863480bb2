"""Mutation testing of one module against that module's own tests (mutmut, one worker).

    python scripts/mutation.py wmr.dynamics            # every mutant of the module
    python scripts/mutation.py wmr.dynamics --sample 40 --seed 1
    python scripts/mutation.py --smoke                 # the CI-sized sample (SMOKE below)
    python scripts/mutation.py --list                  # the modules and their test files

Needs ``pip install -e ".[mutation]"``. Prints the score: detected mutants (killed by a test,
or timed out) over all mutants less those listed in ``tests/mutation_equivalents.toml`` as
equivalent (no behaviour change). Every survivor not listed is printed with its diff. Exit
status 0, or 1 when mutmut fails or the score is below ``--fail-under``, 2 on bad arguments.

How: mutmut's configuration (``[tool.mutmut]`` in pyproject.toml) is loaded, then narrowed to
the module (``only_mutate``) and its test files (the test selection) before mutmut's ``run`` is
called in this process, with the module's mutant names so every one is run afresh (mutmut would
otherwise keep a verdict cached from an earlier run). ``mutants/`` (mutmut's work directory,
ignored by git) is rebuilt for every run, so a stale copy of a renamed or deleted file cannot
leak into the results. One run at a time per working tree: a second one waits for the lock.

Nothing of ``wmr`` is imported here: the tests must import mutmut's mutated copy, which mutmut
puts first on ``sys.path`` (the editable install's finder comes after it).
"""

from __future__ import annotations

import argparse
import fcntl
import fnmatch
import os
import random
import shutil
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EQUIVALENTS = ROOT / "tests" / "mutation_equivalents.toml"

# the plug-in loader's and its value checks' tests (wmr.control.plugins, wmr.control.plugin_values)
_PLUGIN_TESTS = [
    "tests/test_api.py",
    "tests/test_plugins.py",
    # kept out (they run in the suite): the subprocess test; the reports and videos of a
    # plug-in's run (wmr.analysis.metrics, compare, render); the MuJoCo twins of the ideal runs
    "--deselect=tests/test_plugins.py::test_import_wmr_is_light_and_its_surface_resolves",
    "--deselect=tests/test_plugins.py::test_bad_plugin_through_compare_and_render",
    "--deselect=tests/test_plugins.py::test_cli_reports_of_a_controller_plugin",
    "--deselect=tests/test_plugins.py::test_a_trajectory_plugin_is_scored_on_the_pose_and",
    "--deselect=tests/test_plugins.py::test_user_plugin_from_a_toml_path_reproduces_its_"
    "builtin[mujoco",
    "--deselect=tests/test_plugins.py::test_plugin_misbehaving_during_a_run[mujoco",
]

#: module -> the test files that are its own tests (the only ones run against its mutants).
MODULE_TESTS = {
    "wmr.dynamics": ["tests/test_dynamics.py"],
    "wmr.scenario.disturbances": ["tests/test_disturbances.py"],
    "wmr.scenario.references": ["tests/test_references.py"],
    "wmr.scenario.types": ["tests/test_scenario.py"],  # wmr.scenario re-exports these two
    "wmr.scenario.toml": ["tests/test_scenario.py"],
    "wmr.scenario.params": ["tests/test_validate.py", "tests/test_scenario.py"],
    "wmr._validate": ["tests/test_validate.py"],
    "wmr.control.observers": ["tests/test_observers.py"],
    "wmr.control.laws": ["tests/test_controllers.py"],
    "wmr.plants.ideal": ["tests/test_ideal_plant.py", "tests/test_actuators.py"],
    "wmr.actuators": ["tests/test_actuators.py"],
    "wmr.control.plugins": _PLUGIN_TESTS,
    "wmr.control.plugin_values": _PLUGIN_TESTS,
    "wmr.api": ["tests/test_api.py"],
    "wmr.loop": [
        "tests/test_loop.py",
        "tests/test_divergence.py",
        "tests/test_controller_checks.py",
        "tests/test_trace_finish.py",
        "--deselect",
        "tests/test_loop.py::test_one_hour_run_is_finite_bounded_and_does_not_drift",
    ],
    "wmr.control.checks": [
        "tests/test_controller_checks.py",
        "tests/test_loop.py",
        "tests/test_api.py",
        "--deselect",
        "tests/test_loop.py::test_one_hour_run_is_finite_bounded_and_does_not_drift",
    ],
    "wmr.trace.finish": [
        "tests/test_trace_finish.py",
        "tests/test_loop.py",
        "tests/test_divergence.py",
        "--deselect",
        "tests/test_loop.py::test_one_hour_run_is_finite_bounded_and_does_not_drift",
    ],
    "wmr.control.paper_controller": ["tests/test_paper_controller.py"],
    "wmr.control.anti_windup": ["tests/test_anti_windup.py", "tests/test_paper_controller.py"],
    "wmr.plants.base": [
        "tests/test_plant_base.py",
        "tests/test_divergence.py",
        "tests/test_ideal_plant.py",
    ],
    "wmr.plants.damped": ["tests/test_actuators.py", "tests/test_ideal_plant.py"],
    "wmr.plants.mujoco": [
        "tests/test_mujoco_plant_contract.py",
        "tests/test_mujoco_plant.py",
        "tests/test_divergence.py",
        # 60 s of simulation (2.6 s); its unwrapped theta is test_mujoco_plant_contract's
        "--deselect",
        "tests/test_mujoco_plant.py::test_multi_lap_circle_keeps_tracking",
    ],
    "wmr.plants.resolution": [
        "tests/test_mujoco_plant_contract.py",
        "tests/test_mujoco_plant.py",
        "tests/test_divergence.py",
        "tests/test_hostile_motor.py",  # check_resolved's own tests
        # 60 s of simulation (2.6 s); its unwrapped theta is test_mujoco_plant_contract's
        "--deselect",
        "tests/test_mujoco_plant.py::test_multi_lap_circle_keeps_tracking",
    ],
    "wmr.plants.mujoco_actuators": [
        "tests/test_mujoco_plant_contract.py",
        "tests/test_mujoco_plant.py",
        "tests/test_actuators.py",
    ],
    "wmr.batch.ideal": ["tests/test_kernel_plant.py"],
    "wmr.batch.layout": ["tests/test_batch_layout.py"],
    "wmr.batch.spec": ["tests/test_batch_spec.py"],
    "wmr.batch.robots": ["tests/test_batch_robots.py"],
    "wmr.plants": ["tests/test_plants_registry.py"],
    "wmr.batch.record": ["tests/test_batch_record.py"],
    "wmr.batch.result": ["tests/test_batch_result.py"],
    "wmr.batch.fallback": ["tests/test_batch_fallback.py"],
    "wmr.batch.driver": ["tests/test_batch_driver.py"],
    "wmr.envs.core": [
        "tests/test_envs.py",
        "tests/test_envs_core.py",
        "tests/test_hostile_envs.py",
    ],
    "wmr.envs.spaces": [
        "tests/test_envs.py",
        "tests/test_envs_core.py",
        "tests/test_hostile_envs.py",
    ],
    "wmr.envs.gym_env": [
        "tests/test_envs.py",
        "tests/test_envs_core.py",
        "tests/test_hostile_envs.py",
    ],
    "wmr.envs.dm": ["tests/test_envs.py", "tests/test_envs_core.py", "tests/test_hostile_envs.py"],
    # the environments' parts (frames, the recorded controller, the action box) and the RL tests
    "wmr.envs.frames": ["tests/test_envs.py", "tests/test_envs_core.py", "tests/test_render.py"],
    "wmr.envs.recorded": ["tests/test_envs.py", "tests/test_envs_core.py"],
    "wmr.envs.actions": ["tests/test_envs_rl.py", "tests/test_envs.py", "tests/test_envs_core.py"],
    "wmr.envs": ["tests/test_envs.py", "tests/test_envs_core.py"],
    "wmr.analysis.metrics": ["tests/test_metrics.py", "tests/test_batch_record.py"],
}
# An entry may also hold pytest options, e.g. "--deselect", "tests/test_x.py::test_slow": a test
# deselected there is never run against the module's mutants (mutmut maps tests to functions in
# its first, unmutated run, and runs only the tests that reach the mutated function).

#: The CI smoke run: a fixed, seeded sample of one core module's mutants.
SMOKE = {"module": "wmr.scenario.disturbances", "sample": 40, "seed": 12}

# mutmut's exit-code classes (mutmut.stats.status_by_exit_code) that count as detected.
DETECTED = ("killed", "timeout", "segfault")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (the project's bad-input convention)
        print(f"mutation: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _fail(field: str, message: str):
    print(f"mutation: error: {field}: {message}", file=sys.stderr)
    raise SystemExit(2)


def module_path(module: str) -> str:
    """``wmr.dynamics`` -> ``wmr/dynamics.py``, a package ``wmr.plants`` -> its
    ``wmr/plants/__init__.py`` (relative to the repository root)."""
    path = module.replace(".", "/")
    return path + "/__init__.py" if (ROOT / path).is_dir() else path + ".py"


def load_equivalents(module: str) -> dict[str, dict]:
    """The listed equivalent mutants of ``module``: name -> {"change": ..., "reason": ...}."""
    if not EQUIVALENTS.exists():
        return {}
    data = tomllib.loads(EQUIVALENTS.read_text(encoding="utf-8"))
    out = {}
    for i, entry in enumerate(data.get("equivalent", [])):
        missing = [k for k in ("mutant", "change", "reason") if not entry.get(k)]
        if missing:
            _fail(f"{EQUIVALENTS.name}: equivalent[{i}].{missing[0]}", "required")
        if entry["mutant"].startswith(module + ".x"):
            out[entry["mutant"]] = entry
    return out


class Mutants:
    """Every mutant mutmut makes of ``path`` (mutmut's own generator, so the names are the ones
    ``mutmut run`` uses), and each one's diff on demand."""

    def __init__(self, path: str):
        from mutmut.mutation.file_mutation import mutate_file_contents
        from mutmut.utils.format_utils import get_mutant_name

        self.path = path
        self._mutated = mutate_file_contents(path, Path(path).read_text(encoding="utf-8"))
        self.names = [get_mutant_name(Path(path), n) for n in self._mutated.mutant_names]
        self._module = None

    def diff(self, name: str) -> str:
        import difflib

        import libcst as cst
        from mutmut.mutation.diff_apply import read_mutant_function, read_original_function

        if self._module is None:  # the mutated module is large: parse it once
            self._module = cst.parse_module(self._mutated.code)
        pair = (
            read_original_function(self._module, name),
            read_mutant_function(self._module, name),
        )
        orig, mutant = (cst.Module([f]).code.strip().split("\n") for f in pair)
        return "\n".join(difflib.unified_diff(orig, mutant, self.path, self.path, lineterm=""))


def added_lines(diff: str) -> str:
    """The lines the mutant adds, stripped, one string (what an equivalent's ``change`` quotes)."""
    return "\n".join(
        line[1:].strip()
        for line in diff.splitlines()
        if line.startswith("+") and not line.startswith("+++")
    )


def run_mutmut(path: str, tests: list[str], names: list[str], verbose: bool) -> None:
    """mutmut's ``run`` on ``names`` with the configuration narrowed to ``path`` and ``tests``,
    one worker process. Its output (a spinner, then one line per mutant) goes to
    ``mutants/mutmut.log`` unless ``verbose``; it is shown when mutmut fails."""
    from mutmut import configuration

    cfg = configuration.config()
    cfg.only_mutate = [path]
    cfg.do_not_mutate = []
    cfg.pytest_add_cli_args_test_selection = list(tests)
    from mutmut.__main__ import _run  # the body of `mutmut run` (imported after the config)

    Path("mutants").mkdir()
    log = Path("mutants/mutmut.log")
    sys.stdout.flush()
    sys.stderr.flush()
    saved = (os.dup(1), os.dup(2))
    if not verbose:  # at the descriptors: mutmut writes to sys.__stdout__, and forks workers
        with open(log, "wb") as f:
            os.dup2(f.fileno(), 1)
            os.dup2(f.fileno(), 2)
    code = 0
    try:
        _run(names, 1)
    except SystemExit as exc:  # mutmut exits 1 when the clean or forced-fail run fails
        code = exc.code if isinstance(exc.code, int) else 1
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])
    if code:
        if not verbose:
            print(log.read_text(encoding="utf-8", errors="replace")[-6000:], file=sys.stderr)
        print(f"mutation: mutmut stopped with exit status {code} (log: {log})", file=sys.stderr)
        raise SystemExit(1)


def results(path: str) -> dict[str, str]:
    """mutant name -> mutmut's status ("killed", "survived", "no tests", ...) of the last run."""
    from mutmut.mutation.data import SourceFileMutationData
    from mutmut.stats import status_by_exit_code

    data = SourceFileMutationData(path=Path(path))
    data.load()
    return {k: status_by_exit_code[v] for k, v in data.exit_code_by_key.items()}


def resolve(entry: dict, mutants: Mutants) -> tuple[str | None, str]:
    """The mutant an equivalent entry names: the listed one if it still makes the quoted change,
    else the one mutant of the same function that does (mutmut numbers a function's mutants in
    order, so an edit above renumbers them); (None, why) when there is none."""
    name, change = entry["mutant"], entry["change"].strip()

    def makes(n: str) -> bool:
        return change in added_lines(mutants.diff(n))

    if name in mutants.names and makes(name):
        return name, ""
    func = name.rpartition("__mutmut_")[0] + "__mutmut_"
    hits = [n for n in mutants.names if n.startswith(func) and makes(n)]
    if len(hits) == 1:
        return hits[0], f"renumbered: {name} is now {hits[0]}"
    return None, f"no mutant of {func[:-9]} makes the change {change!r}"


def report(
    module: str,
    names: list[str],
    mutants: Mutants,
    status: dict[str, str],
    fail_under: float | None,
) -> int:
    equivalent, notes = {}, []  # mutant name -> reason
    for entry in load_equivalents(module).values():
        name, why = resolve(entry, mutants)
        if name is None:
            notes.append(f"STALE equivalent entry {entry['mutant']}: {why}")
            continue
        if why:
            notes.append(f"note: equivalent entry {why}")
        if name in names:
            st = status.get(name, "not checked")
            if st in DETECTED:
                notes.append(
                    f"STALE equivalent entry {entry['mutant']}: a test now detects it ({st})"
                )
            else:
                equivalent[name] = entry["reason"]
    detected = [n for n in names if status.get(n, "not checked") in DETECTED]
    survivors = [n for n in names if n not in equivalent and n not in set(detected)]
    counted = len(names) - len(equivalent)
    score = 100.0 * len(detected) / counted if counted else 100.0
    by_status: dict[str, int] = {}
    for name in names:
        st = status.get(name, "not checked")
        by_status[st] = by_status.get(st, 0) + 1
    print()
    print(
        f"mutation: {module}: {len(names)} mutants ("
        + ", ".join(f"{n} {s}" for s, n in sorted(by_status.items()))
        + ")"
    )
    for name, reason in equivalent.items():
        print(f"  equivalent {name}: {reason}")
    for note in notes:
        print(f"  {note}")
    for name in survivors:
        print(f"  {status.get(name, 'not checked').upper()} {name}")
        print("    " + mutants.diff(name).replace("\n", "\n    "))
    print(
        f"mutation: {module}: score {score:.1f} % ({len(detected)} of {counted} detected, "
        f"{len(equivalent)} listed equivalent excluded)"
    )
    if fail_under is not None and score < fail_under:
        print(f"mutation: {module}: score below --fail-under {fail_under}", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("module", nargs="?", help=f"one of {', '.join(MODULE_TESTS)}")
    parser.add_argument("--sample", type=int, help="run a seeded sample of this many mutants")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    parser.add_argument(
        "--smoke",
        action="store_true",
        help=f"the CI smoke run: {SMOKE['sample']} mutants of {SMOKE['module']}, "
        f"seed {SMOKE['seed']}",
    )
    parser.add_argument(
        "--only",
        metavar="PATTERN",
        help="only the mutants whose name matches this glob, e.g. "
        "'wmr.scenario.disturbances.xǁRandom*' (for iterating on a few functions)",
    )
    parser.add_argument("--fail-under", type=float, help="exit 1 if the score is below this [%%]")
    parser.add_argument(
        "--verbose",
        action="store_true",
        help="show mutmut's own output (else it goes to mutants/mutmut.log)",
    )
    parser.add_argument("--list", action="store_true", help="list the modules and their tests")
    args = parser.parse_args(argv)

    if args.list:
        for module, tests in MODULE_TESTS.items():
            print(f"{module}: {' '.join(tests)}")
        return 0
    if args.smoke:
        if args.module or args.sample is not None:
            _fail("--smoke", "takes no module or --sample (it is a fixed sample)")
        args.module, args.sample, args.seed = SMOKE["module"], SMOKE["sample"], SMOKE["seed"]
    if args.module is None:
        _fail("module", f"required: one of {', '.join(MODULE_TESTS)}")
    module = args.module.removesuffix(".py").replace("/", ".")
    if module not in MODULE_TESTS:
        _fail("module", f"{args.module!r} is not one of {', '.join(MODULE_TESTS)}")
    if args.sample is not None and args.sample < 1:
        _fail("--sample", f"expected an integer >= 1, got {args.sample}")

    os.chdir(ROOT)  # mutmut reads pyproject.toml and writes mutants/ in the working directory
    try:
        import mutmut  # noqa: F401
    except ImportError:
        _fail("mutmut", 'not installed: pip install -e ".[mutation]"')
    path, tests = module_path(module), MODULE_TESTS[module]
    if not Path(path).is_file():
        _fail("module", f"{path} does not exist")
    for test in tests:
        if not test.startswith("-") and not Path(test.partition("::")[0]).exists():
            _fail("tests", f"{test} (the tests of {module}) does not exist")

    with open(__file__) as lock:  # one run per working tree: they share mutants/
        fcntl.flock(lock, fcntl.LOCK_EX)
        mutants = Mutants(path)
        names = mutants.names
        if args.only:
            names = [n for n in names if fnmatch.fnmatch(n, args.only)]
            if not names:
                _fail("--only", f"{args.only!r} matches no mutant of {module}")
        selected = names
        if args.sample is not None and args.sample < len(names):
            selected = sorted(random.Random(args.seed).sample(names, args.sample), key=names.index)
        print(
            f"mutation: {module}: {len(selected)} of {len(names)} mutants against "
            f"{' '.join(tests)} (mutmut, one worker)",
            flush=True,
        )
        shutil.rmtree("mutants", ignore_errors=True)
        whole = selected is names and not args.only
        run_mutmut(path, tests, [module + ".*"] if whole else selected, args.verbose)
        status = results(path)
    return report(module, selected, mutants, status, args.fail_under)


if __name__ == "__main__":
    sys.exit(main())
