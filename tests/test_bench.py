"""wmr.bench: the benchmark ships in the package, and its workloads are what they say they are.

Speed itself is never asserted (a shared machine's timing is not a test); what is checked is
that each section measures the work its docstring names: the plug-in observer case runs the
same arithmetic as the built-in DOB, so its extra time is the plug-in path alone; the batched
plug-in is its single runs.
"""

from __future__ import annotations

import json

import pytest

from wmr import loop
from wmr.bench import command, plugins, startup
from wmr.scenario import presets


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_plugin_dob_is_the_builtin_dob_bit_for_bit(plant):
    """PluginDOB (update, then estimate, through the registry's Checked wrapper) against the
    built-in FirstOrderDOB's fused step: the same operations in the same order, so every
    recorded signal is identical, not close (the bench's difference is then the path alone)."""
    sc, plug = plugins.plugin_dob_scenarios(presets.get("tuned-velocity").with_duration(0.5))
    assert sc.observer.kind == "dob" and plug.observer.kind == plugins.PLUGIN_DOB_KIND
    a = loop.run(sc, plant, progress=False)
    b = loop.run(plug, plant, progress=False)
    assert a.names == b.names
    for name in a.names:
        assert (a[name] == b[name]).all(), name
    # and the observer does work here: its estimate is not identically zero
    assert abs(a["delta_hat_v"]).max() > 0.01


def test_the_plugin_batch_case_is_batched_and_each_run_its_single_run():
    """The batch section's plug-in case: WheelPD's batch form runs vectorized, and each of its
    runs is the plug-in's single run bit for bit (the ratio compares the same work)."""
    from dataclasses import replace

    from wmr import batch
    from wmr.scenario.params import ControllerParams

    sc = replace(
        presets.get("tuned-velocity").with_duration(0.2),
        gains=None,
        controller=ControllerParams(kind="wmr.bench.plugins:WheelPD"),
    )
    runs = [
        replace(sc, name=f"p{i}", controller=replace(sc.controller, params={"kp": 0.03 + 0.01 * i}))
        for i in range(3)
    ]
    res = batch.run(runs, "mujoco", keep_traces="all")
    assert res.engine == "vectorized" and res.status == ["completed"] * 3
    for i, run in enumerate(runs):
        assert res.traces[i].equal(loop.run(run, "mujoco", progress=False)), i


def test_sections_are_a_registry_and_the_json_names_the_machine(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(command, "SECTIONS", {"ideal": lambda repeat: {"x_per_s": 2.0 * repeat}})
    target = tmp_path / "b.json"
    assert command.main(["--only", "ideal", "--repeat", "2", "--json", str(target)]) == 0
    data = json.loads(target.read_text())
    assert data["x_per_s"] == 4.0
    assert set(data["machine"]) >= {"cpu", "cores", "python", "numpy", "mujoco", "wmr"}
    assert data["command"] == f"wmr bench --only ideal --repeat 2 --json {target}"
    # never replaced: a second run naming the same file is refused before any timing
    assert command.main(["--only", "ideal", "--json", str(target)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("wmr: error: json: ") and "exists" in err[0]


def test_startup_section_times_new_processes_and_names_a_failed_run(monkeypatch):
    """The start-up figures come from new processes: a run that sleeps 0.3 s in the child
    takes at least that long from the parent's clock (warm and cold alike), and the import
    alone less; a child that fails is a one-line skip naming its last words, not a
    traceback."""
    monkeypatch.setattr(startup, "RUN", "import time; time.sleep(0.3)")
    monkeypatch.setattr(startup, "IMPORT", "pass")
    got = startup.bench_startup(1)
    assert got["startup_cold_run_s"] >= 0.3 and got["startup_warm_run_s"] >= 0.3
    assert got["startup_import_s"] < got["startup_warm_run_s"]
    monkeypatch.setattr(startup, "RUN", "raise ValueError('no kernels')")
    assert startup.bench_startup(1) == {
        "startup": "skipped: the start-up run failed: ValueError: no kernels"
    }
