"""System identification of the robot's reduced model (issue 16, items 4-5).

* :mod:`wmr.identify.excitation`: open-loop excitation (chirp, Manchester PRBS) as a
  :class:`wmr.api.Controller` and the named scenarios ``identify-chirp``, ``identify-prbs``;
* :mod:`wmr.identify.log`: the CSV log format, its importer (units, monotonic time, gaps) and
  the exporter from a run's trace;
* :mod:`wmr.identify.reduced`: least squares on the summed per-step identity of the sampled loop
  (m_v, m_w, viscous and Coulomb friction per channel) with 95 % intervals;
* :mod:`wmr.identify.mjcf`: the MJCF model's parameters fitted with MuJoCo's ``mujoco.sysid`` (an
  optional extra), on the problem of :mod:`wmr.identify.mjcf_model` (the parameter registry,
  the start scenario's model) and the replay of :mod:`wmr.identify.mjcf_replay`;
* :mod:`wmr.identify.replay`: a log's torques replayed open loop on a plant, residual per signal.
"""
