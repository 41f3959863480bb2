"""Many runs at once: N scenarios of one structure in one compiled loop over time.

::

    import wmr.batch, wmr.scenario.presets
    from dataclasses import replace
    base = wmr.presets.get("paper-velocity").with_duration(10.0)
    runs = [replace(base, name=f"g{g}", observer=replace(base.observer, gamma=(g, g)))
            for g in (2.0, 5.0, 10.0, 20.0)]
    result = wmr.batch.run(runs, "ideal")             # or "mujoco"
    result.status, result.metrics[0]["rms_de_v"]

Each batched run equals its single run (:func:`wmr.loop.run`) bit for bit: both run the
compiled loop (:mod:`wmr.kernel`), on the ideal plant and on MuJoCo. Modules, one concept
each:

* :mod:`wmr.batch.spec`: which scenarios share a batch (:func:`compatible`, :func:`group`),
  :mod:`wmr.batch.layout` the disturbance's structure they share;
* :mod:`wmr.batch.robots`: the per-run robot models (compiled once per distinct robot, or
  patched), :mod:`wmr.batch.ideal` the payloads a plant refuses;
* :mod:`wmr.batch.record`: the kept runs' traces (every run's metrics are the loop's own);
* :mod:`wmr.batch.driver`: the loop (:func:`run`); :mod:`wmr.batch.fallback` the per-run
  path of plug-ins and of diverged runs; :mod:`wmr.batch.result`: :class:`BatchResult`.
"""

from wmr.batch.driver import run
from wmr.batch.result import STATUSES, BatchResult
from wmr.batch.spec import compatible, group, structure

__all__ = ["BatchResult", "STATUSES", "compatible", "group", "run", "structure"]
