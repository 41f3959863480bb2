"""Sweeps and Monte Carlo: many runs of one scenario with some fields varied, in batches.

``wmr sweep SCENARIO --grid KEY=V1,V2 --sample KEY=DIST --samples N`` (:mod:`.command`) is
built from one module per concept:

* :mod:`.keys`: scenario fields by their dotted TOML path, read and set in the TOML dict;
* :mod:`.distributions`: grid values and distributions as text;
* :mod:`.spec`: the sweep (:class:`~.spec.SweepSpec`) and its ``sweep.toml``;
* :mod:`.expand`: the runs (validated scenarios) and their batches;
* :mod:`.worker`: one batch through :func:`wmr.batch.run`, on any worker;
* :mod:`.executors`: in-process, local processes, Dask (one interface);
* :mod:`.results`: the resume state and the results table (Parquet and CSV);
* :mod:`.figures`: metric vs parameter, with spread;
* :mod:`.runner`: the loop over batches that ties them together.
"""
