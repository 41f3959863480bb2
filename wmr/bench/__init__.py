"""``wmr bench``: the speed of the closed loop, as rates and ratios measured in one run.

One module per section (:data:`wmr.bench.command.SECTIONS`): the closed loop on each plant and
the renderer (:mod:`wmr.bench.command`), the plug-in path (:mod:`wmr.bench.plugins`), the
actuators (:mod:`wmr.bench.actuators`), batches (:mod:`wmr.bench.batch`) and sweeps
(:mod:`wmr.bench.sweep`). ``python -m wmr.bench`` is ``wmr bench``.
"""
