"""Studies on both plants: named disturbance scenarios, the rejection sweep and the noise study.

**Study scenarios** (:data:`STUDY_SCENARIOS`, usable wherever a preset is, e.g. ``wmr compare
study-incline``): straight-line driving at ``v = 1 m/s`` with the tuned gains
(:data:`wmr.scenario.tuning.TUNED_GAINS`, zeta = 0.7) and the DOB at gamma = 20 rad/s, each facing
one disturbance of an unknown environment. The physical ones (incline, friction patch) exist only
on the MuJoCo plant: on the ideal plant the same scenario runs on a flat, uniform floor.

**Rejection study** (:func:`rejection_study`): for each observer kind and plant, straight-line
motion (v_d = 1 m/s, omega_d = 0) with ``d_v = A_v sin(w t)``, ``d_w = A_w sin(w t)`` at
log-spaced frequencies; the steady amplitudes of ``e'`` (velocity ripple) and of
``dbar - delta_hat`` (estimation error, :func:`wmr.analysis.responses.effective_disturbance`) are
measured by a least-squares sinusoid fit over an integer number of periods after the transient and
compared with the continuous analytic curves and the exact sampled-loop response
(:mod:`wmr.analysis.responses`).

**Noise study** (:func:`noise_study`): the same straight line without disturbance, with seeded
white noise on the controller's v and omega: RMS of the estimation error and of the torque per
observer, against the sampled loop's prediction.

One module per study, all re-exported here (``from wmr import studies`` keeps working):

- :mod:`wmr.studies.scenarios`: the named study scenarios and :func:`straight_line`;
- :mod:`wmr.studies.rejection`: the rejection sweep, its analytic curves and outputs;
- :mod:`wmr.studies.noise`: the noise study and its outputs;
- :mod:`wmr.studies.saturation`: the saturation study (motor limits and anti-windup) and its
  outputs;
- :mod:`wmr.studies.mismatch`: the model-mismatch study (a wrong nominal inertia, against the
  sampled loop's prediction, :mod:`wmr.studies.mismatch_model`), its outputs in
  :mod:`wmr.studies.mismatch_report`;
- :mod:`wmr.studies.sensors`: the rejection and noise studies on the sensor axes (actuator
  delay, encoder quantization);
- :mod:`wmr.studies.writers`: the CSV / JSON helpers they share.

A new study is a module here that builds its scenarios with :func:`straight_line` and writes
with :mod:`wmr.studies.writers`; ``wmr.studies.scenarios`` imports no output code (the scenario
catalogue, :func:`wmr.scenario.presets.catalog`, imports it).
"""

# ``_X as _X``: private helpers re-exported on purpose, reachable as ``wmr.studies._X`` as before
# the split.
from wmr.studies import mismatch as mismatch
from wmr.studies import mismatch_report as mismatch_report
from wmr.studies import sensors as sensors  # the sensor axes
from wmr.studies.mismatch import QUICK_MISMATCH, MismatchConfig, mismatch_study
from wmr.studies.mismatch_report import write_mismatch
from wmr.studies.noise import (
    NOISE_TEXT,
    QUICK_NOISE,
    NoiseConfig,
    noise_scenario,
    noise_study,
    noise_summary,
    write_noise,
)
from wmr.studies.noise import _noise_stats as _noise_stats
from wmr.studies.rejection import (
    QUICK_REJECTION,
    REJECTION_TEXT,
    RejectionConfig,
    analytic_curves,
    measure_rejection,
    predictions,
    rejection_scenario,
    rejection_study,
    rejection_summary,
    write_rejection,
)
from wmr.studies.saturation import (
    QUICK_SATURATION,
    SATURATION_TEXT,
    SaturationConfig,
    paper_clipping,
    saturation_scenario,
    saturation_study,
    saturation_summary,
    write_saturation,
)
from wmr.studies.scenarios import (
    OBSERVERS,
    STUDY_INCLINE,
    STUDY_PATCH,
    STUDY_SCENARIOS,
    STUDY_V,
    straight_line,
)
from wmr.studies.scenarios import _study_scenarios as _study_scenarios
from wmr.studies.writers import _cfg_dict as _cfg_dict
from wmr.studies.writers import _g as _g
from wmr.studies.writers import write_rows

__all__ = [
    "NOISE_TEXT",
    "QUICK_MISMATCH",
    "MismatchConfig",
    "mismatch_study",
    "write_mismatch",
    "OBSERVERS",
    "QUICK_NOISE",
    "QUICK_REJECTION",
    "QUICK_SATURATION",
    "REJECTION_TEXT",
    "SATURATION_TEXT",
    "STUDY_INCLINE",
    "STUDY_PATCH",
    "STUDY_SCENARIOS",
    "STUDY_V",
    "NoiseConfig",
    "RejectionConfig",
    "SaturationConfig",
    "analytic_curves",
    "measure_rejection",
    "noise_scenario",
    "noise_study",
    "noise_summary",
    "paper_clipping",
    "predictions",
    "rejection_scenario",
    "rejection_study",
    "rejection_summary",
    "saturation_scenario",
    "saturation_study",
    "saturation_summary",
    "straight_line",
    "write_noise",
    "write_rejection",
    "write_rows",
    "write_saturation",
]
