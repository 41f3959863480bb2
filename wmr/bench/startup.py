"""wmr bench's ``startup`` section: what the compiled loop's first call costs a new process.

A short run (``paper-velocity``, 0.1 s, the ideal plant: the compiled loop) in a fresh Python
process, timed from the process's start to its exit:

* cold: with an empty numba cache (``NUMBA_CACHE_DIR`` a new directory), as the first run
  after an install: the kernels are compiled;
* warm: the same command again, with the cache the cold run wrote (every later process);

beside the import alone (``wmr.loop`` and the presets, no run) in the same environment, so
``startup_warm_over_import`` says what loading the cached kernels and the run add to the
import. The cold run is measured once (only the first is cold); warm and import are best of
``repeat``. Seconds, not rates: a start-up is paid once per process.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

#: The timed run: the compiled loop's first call in the process (docs/compiled-loop.md).
RUN = (
    "from wmr import loop; from wmr.scenario import presets; "
    "loop.run(presets.get('paper-velocity').with_duration(0.1), 'ideal', progress=False)"
)
IMPORT = "import wmr.loop, wmr.scenario.presets"


def _wall(code: str, env: dict) -> float:
    """Wall time [s] of ``python -c code`` in a new process; RuntimeError with its last
    words if it fails."""
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False
    )
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise RuntimeError(f"the start-up run failed: {tail}")
    return wall


def bench_startup(repeat: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="wmr-bench-numba-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        try:
            cold = _wall(RUN, env)
            warm = min(_wall(RUN, env) for _ in range(repeat))
            imported = min(_wall(IMPORT, env) for _ in range(repeat))
        except RuntimeError as exc:
            return {"startup": f"skipped: {exc}"}
    return {
        "startup_import_s": imported,
        "startup_cold_run_s": cold,
        "startup_warm_run_s": warm,
        "startup_warm_over_import": warm / imported,
    }
