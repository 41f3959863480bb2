"""``wmr evaluate``: a controller scored on a fixed, versioned suite of tracking tasks
(docs/evaluate.md).

* :mod:`wmr.evaluate.suite`: the tasks (:data:`~wmr.evaluate.suite.SUITE`, its version and
  digest);
* :mod:`wmr.evaluate.contestants`: the controllers scored (built-ins, plug-ins, scenario
  files);
* :mod:`wmr.evaluate.score`: the scores of one run from its trace, and its failures;
* :mod:`wmr.evaluate.runner`: the runs on the batch engine through ``wmr sweep``'s
  executors (local processes or Dask);
* :mod:`wmr.evaluate.leaderboard`: ranks, the overview and the files;
* :mod:`wmr.evaluate.figures`: per-task bars, the overview, the best and worst paths;
* :mod:`wmr.evaluate.command`: the command line.
"""
