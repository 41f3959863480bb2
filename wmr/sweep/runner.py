"""Running a sweep: its batches through an executor, each kept as it finishes, then the
results written at once.

:func:`run_sweep` takes the validated runs and their batches, submits every batch that the
resume state does not hold yet, keeps each outcome on disk as it arrives (traces, then the
batch's part: :class:`wmr.sweep.results.State`), shows a progress bar (runs done, diverged,
failed, rate) and, when all are there, writes ``results.parquet``, ``results.csv``,
``sweep.toml``, the summary figures and the kept traces into the output directory in one
atomic step (:class:`wmr.outputs.outdir.OutputDir`), then removes the state.

A run that diverges or fails is a row with its error; a task lost to its worker (a process
that died, a Dask worker that left) is submitted once more, and after a second loss its runs
are rows with that error. Anything that stops the sweep itself (Ctrl-C, SIGTERM, SIGKILL, a
full disk) leaves the finished batches in the state for ``--resume``.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wmr.errors import one_line
from wmr.outputs import interrupts
from wmr.outputs.outdir import OutputDir
from wmr.outputs.pathnames import display_path
from wmr.sweep import results as R
from wmr.sweep.worker import Outcome, Task, run_batch

#: Times a task lost to its worker is submitted in all.
ATTEMPTS = 2


@dataclass
class Summary:
    """What a finished sweep did."""

    out: Path
    runs: int
    status: dict[str, int]
    batches: int
    resumed_runs: int
    wall: float  # [s] the whole command's share: runs, table, figures
    run_wall: float  # [s] running the batches (this session's)
    executor: str
    files: list[str] = field(default_factory=list)
    task_wall: list[float] = field(default_factory=list)  # [s] per batch run here


def kept_runs(keep, runs: int) -> set[int]:
    """The runs whose traces are kept: none, all, or N spread evenly over the run order
    (the first and the last among them)."""
    if keep == "none":
        return set()
    if keep == "all" or keep >= runs:
        return set(range(runs))
    return {int(i) for i in np.round(np.linspace(0, runs - 1, keep))}


def _progress(total: int, initial: int, enabled: bool | None):
    if enabled is None:
        enabled = sys.stderr.isatty()
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        desc="sweep",
        unit="run",
        disable=not enabled,
        dynamic_ncols=True,
        file=sys.stderr,
    )


def run_sweep(
    spec,
    spec_text: str,
    runs: list,
    batches: list,
    out: Path,
    executor,
    state,
    *,
    resume: bool,
    force: bool,
    progress: bool | None = None,
    figures: bool = True,
) -> Summary:
    """Run ``batches`` of ``runs`` on ``executor`` into ``out`` (module docstring). ``state``:
    the :class:`~wmr.sweep.results.State`, checked by the caller; ``executor`` is closed at
    the end."""
    t0 = time.perf_counter()
    keep = kept_runs(spec.keep_traces, len(runs))
    with executor:
        if resume:  # before the state is taken: a damaged one is said, and left as it is
            state.match(batches)
        state.open(resume)
        try:
            done = state.done()
            todo = [b for b in batches if b.id not in done]
            resumed = len(runs) - sum(len(b.indices) for b in todo)
            counts = _counts(state) if done else dict.fromkeys(R.STATUS, 0)
            bar = _progress(len(runs), resumed, progress)
            walls: list[float] = []
            t_run = time.perf_counter()
            try:
                _run_all(todo, runs, spec, keep, executor, state, bar, counts, walls)
            finally:
                bar.close()
            run_wall = time.perf_counter() - t_run
            parts = state.table()
            table = R.results_table(spec, runs, parts, spec_text)
            files = _write(out, force, spec, spec_text, table, state, figures)
        except BaseException:
            n = (
                sum(R.State.part_runs(p) for p in state.done().values())
                if state.path.exists()
                else 0
            )
            state.release()
            if n:
                print(
                    f"wmr: sweep: {n} of {len(runs)} runs are kept in "
                    f"{display_path(state.path)}/; the same command with --resume "
                    f"finishes the sweep",
                    file=sys.stderr,
                )
            raise
    state.remove()
    status = {
        s: int(c)
        for s, c in zip(
            *np.unique(table.column("status").to_numpy(zero_copy_only=False), return_counts=True),
            strict=True,
        )
    }
    return Summary(
        out,
        len(runs),
        {s: status.get(s, 0) for s in R.STATUS},
        len(batches),
        resumed,
        time.perf_counter() - t0,
        run_wall,
        executor.description,
        files,
        walls,
    )


def _counts(state) -> dict[str, int]:
    table = state.table()
    col = table.column("status").to_pylist()
    return {s: col.count(s) for s in R.STATUS}


def _run_all(todo, runs, spec, keep, executor, state, bar, counts, walls) -> None:
    def task(b) -> Task:
        return Task(
            b.id,
            b.indices,
            tuple(runs[i].scenario for i in b.indices),
            spec.plant,
            tuple(p for p, i in enumerate(b.indices) if i in keep),
            executor.threads,
        )

    pending = todo
    for attempt in range(1, ATTEMPTS + 1):
        futures = {executor.submit(run_batch, task(b)): b for b in pending}
        lost = []
        for f in executor.as_completed(futures):
            b = futures[f]
            try:
                outcome = f.result()
            except Exception as exc:  # run_batch never raises: the worker itself was lost
                if attempt < ATTEMPTS:
                    lost.append(b)
                    continue
                outcome = Outcome.failed(
                    task(b), f"worker lost: {type(exc).__name__}: {one_line(exc, 200)}"
                )
            with interrupts.deferred():  # a part is written whole, or not at all
                state.write(outcome, len(runs))
            walls.append(outcome.wall)
            for s in outcome.status:
                counts[s] = counts.get(s, 0) + 1
            bar.set_postfix_str(
                f"{counts.get('diverged', 0)} diverged, {counts.get('failed', 0)} failed",
                refresh=False,
            )
            bar.update(len(outcome.indices))
        if not lost:
            return
        pending = lost


def _write(out: Path, force: bool, spec, spec_text: str, table, state, figures: bool) -> list[str]:
    from wmr import plots
    from wmr.sweep.figures import summary_figures

    with OutputDir(out, force=force) as tmp:
        files = R.write_table(tmp, table)
        (tmp / "sweep.toml").write_text(spec_text)
        files.append("sweep.toml")
        kept = [
            t
            for t in (table.column("trace").to_pylist() if "trace" in table.column_names else [])
            if t
        ]
        if kept:
            (tmp / "traces").mkdir()
            for name in kept:
                try:
                    os.link(state.path / name, tmp / name)
                except OSError:  # no hard links here: a copy
                    shutil.copy2(state.path / name, tmp / name)
            files.append(f"traces/ ({len(kept)})")
        with np.errstate(all="ignore"):
            for stem, fig in (summary_figures(spec, table) if figures else {}).items():
                plots.save(fig, tmp / f"{stem}.png")
                files.append(f"{stem}.png")
    return files
