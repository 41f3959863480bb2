"""A sweep's results on disk: the resume state while it runs, the results table at the end.

While a sweep into ``OUT`` runs, each finished batch is kept in its **resume state**, the
hidden directory ``.OUT.sweep/`` beside ``OUT``::

    sweep.toml                    the spec (wmr.sweep.spec.dumps): --resume must match it
    parts/batch-000012.parquet    one per finished batch: run, status, error, trace, metrics
    traces/run-000034.npz         kept traces (--keep-traces)

A part is written to a temporary name and renamed, so a part that exists is complete, and its
traces were written before it; its schema metadata ``wmr_sweep`` holds the fingerprint of the
sweep it belongs to (:func:`fingerprint`; a part of a wmr before it has none). Before a state
is resumed, or refused for want of ``--resume``, every part is read and checked
(:meth:`State.verify`, :meth:`State.match`): a file that is truncated, empty, not Parquet, of
another sweep or of another batch, and a missing or unreadable ``sweep.toml``, are one error
naming the file as damaged resume state, with nothing written or removed; ``--force``
(without ``--resume``) starts the sweep over.

The directory is locked (``flock``) by the sweep that holds it; a sweep killed by any means
(Ctrl-C, SIGTERM, SIGKILL, a crash) leaves it for ``--resume``, which runs only the batches
without a part. When every batch has its part, the results are
written into ``OUT`` atomically (:class:`wmr.outputs.outdir.OutputDir`) and the state is removed.

The **results table** (``results.parquet``, and ``results.csv`` with the same columns), one
row per run in run order:

* ``run``; ``point`` (grid point) with a grid; ``sample`` (draw) with samples;
* one column per swept KEY, named by it, holding the run's value (a list value as TOML text);
* ``status``: ``completed``, ``diverged`` or ``failed``; ``error``: one line, empty if none;
* ``trace``: the run's trace file under ``traces/`` when kept;
* the metrics (:mod:`wmr.analysis.metrics`; a diverged run's are those of its finite partial trace,
  a failed run has none): empty where a metric is undefined, never NaN.

The Parquet file's schema metadata ``wmr_sweep_toml`` holds ``sweep.toml``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import tomllib
from pathlib import Path

from wmr.errors import ConfigError, one_line
from wmr.outputs.pathnames import display_path

try:
    import fcntl
except ImportError:  # Windows: no lock (a second sweep into one --out is not detected)
    fcntl = None

STATE_SUFFIX = ".sweep"
SPEC_FILE = "sweep.toml"
FIXED = ("run", "point", "sample")
STATUS = ("completed", "diverged", "failed")


def _arrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # a dependency: only a broken install lacks it
        raise ConfigError("sweep: pyarrow is not installed (pip install -e .)") from None
    return pa, pq


def state_path(target: Path) -> Path:
    return target.parent / f".{target.name}{STATE_SUFFIX}"


def trace_name(index: int, runs: int) -> str:
    return f"traces/run-{index:0{max(6, len(str(runs - 1)))}d}.npz"


#: The key of a part's schema metadata that holds its sweep's :func:`fingerprint`.
PART_KEY = b"wmr_sweep"
#: The columns every part has, with their arrow type names; the others are metrics (double).
PART_COLUMNS = {"run": "int64", "status": "string", "error": "string", "trace": "string"}


def fingerprint(spec_text: str) -> str:
    """SHA-256 of ``sweep.toml`` without its comment lines (which name the wmr version): the
    same lines :meth:`State.check` compares, so a part belongs to exactly the sweeps that may
    resume it."""
    body = "\n".join(ln for ln in spec_text.splitlines() if not ln.startswith("#"))
    return hashlib.sha256(body.encode("utf-8", "surrogatepass")).hexdigest()


def damaged(path: Path, why: str) -> ConfigError:
    """The error of a damaged file of a resume state (module docstring)."""
    return ConfigError(
        f"{display_path(path)}: damaged resume state ({one_line(why, 160)}); "
        f"--force without --resume starts the sweep over"
    )


class State:
    """The resume state of a sweep into ``target`` (module docstring)."""

    def __init__(self, target: Path, spec_text: str | None = None):
        self.target = Path(target)
        self.path = state_path(self.target)
        self.spec_text = spec_text
        self._fd: int | None = None

    # -- checks (no side effects) --------------------------------------------------------------

    def check(self, resume: bool, force: bool) -> int:
        """Whether this sweep may use the state: the number of runs already done (0 when there
        is no state, or ``force`` without ``resume`` starts over). ConfigError if another
        sweep holds it, if it is there without ``--resume`` or ``--force``, or if it belongs
        to a different sweep (checked when this state was given the spec's text)."""
        if not self.path.exists():
            return 0
        shown = display_path(self.path)
        fd = self._try_lock()
        if fd is None:
            raise ConfigError(
                f"out: another sweep into {display_path(self.target)} is running (it holds {shown})"
            )
        os.close(fd)
        done = len(self.done())
        if not done or (force and not resume):  # nothing to keep, or starting over
            return 0
        # a damaged state is said as such, with or without --resume: telling a plain rerun
        # to pass --resume would only lead to the same fault
        theirs, parts = self.verify()
        runs = sum(t.num_rows for t in parts.values())
        if not resume:
            raise ConfigError(
                f"out: an interrupted sweep into {display_path(self.target)} "
                f"left {shown} ({runs} runs done); pass --resume to finish "
                f"it, or --force to start over"
            )
        if self.spec_text is not None and theirs != self.spec_text:
            a = [ln for ln in theirs.splitlines() if not ln.startswith("#")]
            b = [ln for ln in self.spec_text.splitlines() if not ln.startswith("#")]
            diff = next(
                ((x, y) for x, y in zip(a, b, strict=False) if x != y),
                (f"{len(a)} lines", f"{len(b)} lines"),
            )
            raise ConfigError(
                f"resume: {shown} holds another sweep ({diff[0]!r} there, "
                f"{diff[1]!r} here); give the same arguments, or --force to "
                f"start over"
            )
        return runs

    def _recorded(self) -> str:
        """The state's ``sweep.toml``; :func:`damaged` if it is missing or unreadable."""
        path = self.path / SPEC_FILE
        try:
            return path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise damaged(path, "missing") from None
        except (OSError, UnicodeDecodeError) as exc:
            why = getattr(exc, "strerror", None) or exc
            raise damaged(path, f"cannot read it: {why}") from None

    def verify(self) -> tuple[str, dict]:
        """The recorded ``sweep.toml`` and every finished batch's part (batch id -> arrow
        table), each checked: :func:`damaged` naming the first file that is not what this
        state's sweep wrote (module docstring)."""
        text = self._recorded()
        try:
            runs = tomllib.loads(text)["sweep"]["runs"]
        except (tomllib.TOMLDecodeError, KeyError, TypeError) as exc:
            why = f"not a sweep file: {exc}" if str(exc) else "not a sweep file"
            raise damaged(self.path / SPEC_FILE, why) from None
        if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
            raise damaged(self.path / SPEC_FILE, f"sweep.runs is {runs!r}")
        want = fingerprint(text)
        parts, seen = {}, {}
        for batch, path in self.done().items():
            table = self.read_part(path, want)
            for run, trace in zip(
                table.column("run").to_pylist(), table.column("trace").to_pylist(), strict=True
            ):
                if run is None or not 0 <= run < runs:
                    raise damaged(path, f"run {run!r} is not one of this sweep's {runs} runs")
                if run in seen:
                    raise damaged(path, f"run {run} is also in {seen[run].name}")
                seen[run] = path
                if trace is not None and (
                    trace != trace_name(run, runs) or not (self.path / trace).is_file()
                ):
                    raise damaged(path, f"run {run}'s trace {trace} is not in the state")
            parts[batch] = table
        return text, parts

    @staticmethod
    def read_part(path: Path, want: str | None = None):
        """The part at ``path`` as an arrow table, checked (its file, its columns, its
        statuses and, given ``want``, its sweep's fingerprint); :func:`damaged` otherwise."""
        pa, pq = _arrow()
        if not path.is_file():
            raise damaged(path, "not a file")
        try:
            table = pq.ParquetFile(path).read()
        except (pa.ArrowException, OSError, ValueError) as exc:  # truncated, empty, not Parquet
            raise damaged(path, f"unreadable: {exc}") from None
        theirs = (table.schema.metadata or {}).get(PART_KEY)
        # a part without one was written by a wmr before fingerprints: its sweep.toml, which
        # the resumed sweep must match, is all there is to go by
        if want is not None and theirs is not None and theirs != want.encode():
            raise damaged(path, "written by another sweep")
        types = {f.name: str(f.type) for f in table.schema}
        for name, kind in PART_COLUMNS.items():
            if types.get(name) != kind:
                raise damaged(path, f"column {name!r} is {types.get(name, 'missing')}")
        for name, kind in types.items():
            if name not in PART_COLUMNS and kind != "double":
                raise damaged(path, f"metric column {name!r} is {kind}")
        if table.num_rows == 0:
            raise damaged(path, "holds no runs")
        bad = set(table.column("status").to_pylist()) - set(STATUS)
        if bad:
            raise damaged(path, f"status {sorted(bad, key=str)[0]!r}")
        return table

    def match(self, batches) -> None:
        """Each finished batch's part holds exactly that batch's runs (:func:`damaged`
        otherwise): a part renamed, or copied from another state of the same sweep."""
        ids = {b.id: b for b in batches}
        for batch, path in self.done().items():
            if batch not in ids:
                raise damaged(path, f"this sweep has no batch {batch}")
            runs = self.read_part(path).column("run").to_pylist()
            if runs != list(ids[batch].indices):
                raise damaged(path, f"holds runs {runs}, not batch {batch}'s")

    def recorded_batch_size(self) -> int | None:
        """The batch size of the interrupted sweep in the state (None without one): a resumed
        sweep keeps it, whatever its workers now."""
        if not self.path.exists() or not self.done():
            return None
        try:
            size = tomllib.loads(self._recorded())["sweep"]["batch_size"]
        except (tomllib.TOMLDecodeError, KeyError, TypeError, ConfigError):
            return None
        return size if isinstance(size, int) and not isinstance(size, bool) else None

    def _try_lock(self) -> int | None:
        if fcntl is None:
            return os.open(self.path, os.O_RDONLY)
        fd = os.open(self.path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return None
        return fd

    # -- use -----------------------------------------------------------------------------------

    def open(self, resume: bool) -> None:
        """Take the state (locked for as long as this process holds it): the existing one with
        ``resume``, else a new one (an old one is removed: :meth:`check` said ``--force``)."""
        try:
            if self.path.exists() and not (resume and self.done()):
                fd = self._try_lock()
                if fd is None:
                    raise ConfigError(f"out: another sweep is using {display_path(self.path)}")
                shutil.rmtree(self.path)
                os.close(fd)
            if not self.path.exists():
                self.target.parent.mkdir(parents=True, exist_ok=True)
                tmp = Path(
                    tempfile.mkdtemp(prefix=self.path.name + ".new-", dir=self.target.parent)
                )
                try:
                    (tmp / "parts").mkdir()
                    (tmp / "traces").mkdir()
                    (tmp / SPEC_FILE).write_text(self.spec_text)
                    os.replace(tmp, self.path)  # the state appears complete, spec included
                except OSError:
                    shutil.rmtree(tmp, ignore_errors=True)
                    raise
            self._fd = self._try_lock()
        except OSError as exc:
            raise ConfigError(
                f"out: cannot write {display_path(self.path)}: {exc.strerror or exc}"
            ) from None
        if self._fd is None:
            raise ConfigError(f"out: another sweep is using {display_path(self.path)}")

    def done(self) -> dict[int, Path]:
        """Batch id -> its part, for every finished batch."""
        out = {}
        parts = self.path / "parts"
        if parts.is_dir():
            for p in parts.iterdir():
                name = p.name
                if name.startswith("batch-") and name.endswith(".parquet"):
                    try:
                        out[int(name[6:-8])] = p
                    except ValueError:
                        continue
        return dict(sorted(out.items()))

    @staticmethod
    def part_runs(path: Path) -> int:
        _, pq = _arrow()
        return pq.ParquetFile(path).metadata.num_rows

    def write(self, outcome, runs: int) -> None:
        """Keep a finished batch: its traces, then its part (atomically)."""
        pa, pq = _arrow()
        names = {}
        for pos, trace in sorted(outcome.traces.items()):
            index = outcome.indices[pos]
            names[index] = trace_name(index, runs)
            trace.save(self.path / names[index])
        cols: dict[str, list] = {
            "run": list(outcome.indices),
            "status": outcome.status,
            "error": outcome.error,
            "trace": [names.get(i) for i in outcome.indices],
        }
        metric_names = list(dict.fromkeys(k for m in outcome.metrics for k in m))
        for k in metric_names:
            cols[k] = [m.get(k) for m in outcome.metrics]
        schema = pa.schema(
            [
                ("run", pa.int64()),
                ("status", pa.string()),
                ("error", pa.string()),
                ("trace", pa.string()),
            ]
            + [(k, pa.float64()) for k in metric_names]
        )
        table = pa.table(cols, schema=schema.with_metadata({PART_KEY: fingerprint(self.spec_text)}))
        final = self.path / "parts" / f"batch-{outcome.batch:06d}.parquet"
        tmp = final.with_name(f".{final.name}.tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, final)

    def table(self):
        """Every finished batch's rows, in run order (one arrow table)."""
        pa, _ = _arrow()
        tables = [self.read_part(p) for p in self.done().values()]
        if not tables:
            return None
        table = pa.concat_tables(tables, promote_options="default")
        return table.sort_by("run")

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def remove(self) -> None:
        self.release()
        shutil.rmtree(self.path, ignore_errors=True)


# --- the results table ------------------------------------------------------------------------


def _param_column(pa, values: list, kind: str):
    """A parameter column: numbers as float64 (int64 for an integer field), strings, bools;
    anything else (lists, a choice of mixed types) as its TOML text."""
    from wmr.sweep.distributions import toml_value

    if kind == "integer" and all(isinstance(v, int) for v in values):
        return pa.array(values, pa.int64())
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if numbers:
        return pa.array([float(v) for v in values], pa.float64())
    if all(isinstance(v, bool) for v in values):
        return pa.array(values, pa.bool_())
    if all(isinstance(v, str) for v in values):
        return pa.array(values, pa.string())
    return pa.array([toml_value(v) for v in values], pa.string())


def results_table(spec, runs: list, parts, spec_text: str):
    """The results table (module docstring) of the expanded ``runs`` and the state's rows."""
    pa, _ = _arrow()
    if (
        parts is None
        or parts.num_rows != len(runs)
        or parts.column("run").to_pylist() != list(range(len(runs)))
    ):
        raise AssertionError("the sweep's parts do not hold every run once")
    cols, fields = [], []

    def add(name, array):
        cols.append(array)
        fields.append(pa.field(name, array.type))

    add("run", pa.array([r.index for r in runs], pa.int64()))
    if spec.grid:
        add("point", pa.array([r.point for r in runs], pa.int64()))
    if spec.samples:
        add("sample", pa.array([r.sample for r in runs], pa.int64()))
    for j, axis in enumerate(spec.axes):
        add(axis.key, _param_column(pa, [r.values[j] for r in runs], axis.kind))
    add("status", parts.column("status").combine_chunks())
    add("error", parts.column("error").combine_chunks())
    if spec.keep_traces != "none":
        add("trace", parts.column("trace").combine_chunks())
    taken = {f.name for f in fields} | {"trace"}
    for name in parts.column_names:
        if name not in taken:
            add(name, parts.column(name).combine_chunks().cast(pa.float64()))
    schema = pa.schema(fields, metadata={"wmr_sweep_toml": spec_text})
    return pa.Table.from_arrays(cols, schema=schema)


def write_table(directory: Path, table) -> list[str]:
    """``results.parquet`` and ``results.csv`` into ``directory``; their names."""
    import pyarrow.csv as pcsv

    _, pq = _arrow()
    pq.write_table(table, directory / "results.parquet")
    pcsv.write_csv(table, directory / "results.csv")
    return ["results.parquet", "results.csv"]
