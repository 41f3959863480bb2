"""Many runs at once: N scenarios of one structure in one vectorized loop over time.

::

    import wmr.batch, wmr.scenario.presets
    from dataclasses import replace
    base = wmr.presets.get("paper-velocity").with_duration(10.0)
    runs = [replace(base, name=f"g{g}", observer=replace(base.observer, gamma=(g, g)))
            for g in (2.0, 5.0, 10.0, 20.0)]
    result = wmr.batch.run(runs, "ideal")             # or "mujoco"
    result.status, result.metrics[0]["rms_de_v"]

Each batched run equals its single run (:func:`wmr.loop.run`): on the ideal plant to 1e-12
relative (bit for bit but for NumPy's arctan, which may differ from the C library's in the
last bit), on MuJoCo to the same arithmetic (MuJoCo's batch steps each simulation exactly as
a loop over MjData does). Modules, one concept each:

* :mod:`wmr.batch.spec`: which scenarios share a batch (:func:`compatible`, :func:`group`);
* :mod:`wmr.batch.measure`, :mod:`wmr.batch.observers`, :mod:`wmr.batch.control`: the
  measurement, observers and paper controller on arrays of N;
* :mod:`wmr.batch.signals`: the disturbances on arrays of N, with exact antiderivatives;
* :mod:`wmr.batch.mujoco_batch`: the MuJoCo plants (MuJoCo's own thread-pool
  ``mujoco.batch.Batch``; the ideal plant's batch is the compiled loop, :mod:`wmr.kernel`),
  :mod:`wmr.batch.ideal` the payload events, :mod:`wmr.batch.robots` the per-run robot models;
* :mod:`wmr.batch.record`: metrics of every run, traces of the kept ones;
* :mod:`wmr.batch.driver`: the loop (:func:`run`); :mod:`wmr.batch.fallback` the per-run
  path of plug-ins and of diverged runs; :mod:`wmr.batch.result`: :class:`BatchResult`.
"""

from wmr.batch.driver import run
from wmr.batch.result import STATUSES, BatchResult
from wmr.batch.spec import compatible, group, structure

__all__ = ["BatchResult", "STATUSES", "compatible", "group", "run", "structure"]
