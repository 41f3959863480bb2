"""``wmr identify --model mjcf``: the robot's MJCF parameters fitted with MuJoCo's own system
identification toolbox, ``mujoco.sysid``.

mujoco 4.0.1 ships the ``mujoco.sysid`` package, but its dependencies (tabulate, plotly,
jinja2, absl-py, pyyaml, colorama) come only with the extra ``mujoco[sysid]``, which wmr's
optional extra ``identify`` brings (``pip install 'wmr[identify]'``). Without them the
package imports as an empty shell (its ``__init__`` swallows the ModuleNotFoundError), so
availability is judged by its optimizer, not by ``import mujoco.sysid``.

The problem (the parameters, the model they are written to): :mod:`wmr.identify.mjcf_model`;
the replay of the log and its residual: :mod:`wmr.identify.mjcf_replay`.

**The fit.** ``sysid.optimize`` (MuJoCo's bounded Levenberg-Marquardt, ``mujoco.minimize``)
fits the parameters to the replay's weighted residual; ``sysid.calculate_intervals`` gives 95 %
intervals from the Jacobian at the optimum, which assume white measurement noise on the
residual: on a noiseless simulated log the residual is round-off (or model error) and the
intervals say only how well the data pin each parameter down, not an uncertainty.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import math
from dataclasses import dataclass

import numpy as np

from wmr.errors import ConfigError

# the problem and the replay; PARAMETERS, problem and start_scenario are documented names of
# this module too (its __all__)
from wmr.identify.mjcf_model import PARAMETERS, Problem, parameters, problem, start_scenario
from wmr.identify.mjcf_replay import DIVERGED_RESIDUAL, Replay

EXTRA = "identify"
#: at most this many Levenberg-Marquardt iterations (measured: 4-8 from 30 % off)
MAX_ITERS = 50
#: the finite-difference step of the Jacobian, relative to each parameter's value: MuJoCo's
#: constraint solver converges to ~1e-10 relative, so the default 1.5e-8 (absolute) step would
#: difference solver noise; 1e-6 leaves it six orders below the signal (measured)
FD_STEP = 1e-6
LEVEL = 0.95
#: a parameter whose 1 % change moves the weighted replay by less than this rms (in signal
#: spreads) is not determined by the log: the measured fits move it by 1e-3 to 1e-2 (mass,
#: yaw inertia) or below 1e-6 (the friction of tyres that never slip)
UNDETERMINED = 1e-5


def sysid_missing() -> str | None:
    """Why ``mujoco.sysid`` cannot be used here (the missing module), or None if it can."""
    try:
        importlib.import_module("mujoco.sysid._src.optimize")
    except ImportError as exc:
        return getattr(exc, "name", None) or str(exc)
    return None


def require() -> None:
    """ConfigError (one line, ``model:``) unless ``--model mjcf`` can run here."""
    missing = sysid_missing()
    if missing is not None:
        raise ConfigError(
            f"model: 'mjcf' needs MuJoCo's sysid extra (missing module {missing!r}): "
            f"pip install 'wmr[{EXTRA}]' (mujoco[sysid]); or use --model reduced"
        )


# --- the fit ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MjcfFit:
    """The mjcf fit's result (:func:`fit`); dicts by parameter name (:data:`PARAMETERS`).

    Attributes:
        estimate, initial, bounds, half_width: the fitted values, the initial guesses, the
            ``(lower, upper)`` bounds and the 95 % interval half-widths (inf: the data do not
            determine it) [each parameter's unit].
        nominal: the start scenario's values. true: the values of the run's own scenario
            when the fit started from it (None otherwise).
        reduced: the fitted model's reduced inertia (:func:`wmr.model.reduced_inertia`).
        true_reduced: the reduced inertia of the run's robot (None for a CSV log).
        sensitivity: per parameter, the rms change of the weighted residual (in units of the
            signals' spreads) that a 1 % change of it makes at the fit, from the optimizer's
            Jacobian: below :data:`UNDETERMINED` the log does not determine it (the excitation
            does not exercise it: tyre friction in a run that never slips).
        rms: per signal, the rms of the replay minus the log at the start and at the fit
            [the signal's unit]. iterations: of the optimizer.
    """

    name: str
    kind: str
    scenario: str
    perturb: float
    names: tuple[str, ...]
    estimate: dict
    initial: dict
    bounds: dict
    half_width: dict
    nominal: dict
    true: dict | None
    reduced: object
    true_reduced: object | None
    sensitivity: dict
    rms: dict
    units: dict
    iterations: int
    samples: int

    def summary(self) -> dict:
        def num(x):
            return None if not math.isfinite(x) else x

        params = {}
        for n in self.names:
            params[n] = {
                "unit": PARAMETERS[n].unit,
                "estimate": self.estimate[n],
                "initial": self.initial[n],
                "bounds": list(self.bounds[n]),
                "interval_95": [
                    num(self.estimate[n] - self.half_width[n]),
                    num(self.estimate[n] + self.half_width[n]),
                ],
                "scenario": self.nominal[n],
                "sensitivity_1pc": self.sensitivity[n],
                "determined": self.determined(n),
                **({"true": self.true[n]} if self.true is not None else {}),
            }
        red = self.reduced
        return {
            "model": "mjcf",
            "toolbox": "mujoco.sysid",
            "log": self.kind,
            "start_scenario": self.scenario,
            "perturb": self.perturb,
            "level": LEVEL,
            "samples": self.samples,
            "iterations": self.iterations,
            "parameters": params,
            "reduced": {"m_v": red.m_v, "m_w": red.m_w},
            **(
                {
                    "true_reduced": {
                        "m_v": self.true_reduced.m_v,
                        "m_w": self.true_reduced.m_w,
                    }
                }
                if self.true_reduced is not None
                else {}
            ),
            "residual_rms": self.rms,
        }

    def determined(self, name: str) -> bool:
        return self.sensitivity[name] >= UNDETERMINED

    def nominal_toml(self) -> str:
        """The ``[nominal]`` table of the fitted model's reduced inertia."""
        red = self.reduced
        return (
            f"# identified by wmr identify --model mjcf (mujoco.sysid) from {self.name!r}: the\n"
            f"# reduced inertia S^T M S of the fitted MJCF model (wmr.model.reduced_inertia)\n"
            f"[nominal]\nm_v = {red.m_v!r}\nm_w = {red.m_w!r}\n"
        )


def _rms(rep: Replay, prob: Problem, params) -> dict:
    _, pred, _ = rep.residual_fn(params.as_vector(), params, return_pred_all=True)
    p = pred[0].data
    out = {}
    for i, (n, u) in enumerate(zip(rep.signal_names, rep.units, strict=True)):
        d = p[:, i] - rep.measured.data[:, i]
        out[f"{n} [{u}]"] = float(np.sqrt(np.mean(d * d)))
    return out


def fit(log, scenario=None, perturb: float = 0.0, truth=None, params=None) -> MjcfFit:
    """Fit the MJCF parameters of the start scenario (:func:`start_scenario` of ``scenario``)
    to ``log`` from initial guesses ``perturb`` off (module docstring). ``truth``: the run's
    own scenario when ``log`` is a run's, for the true values (reported when the fit starts
    from it, ``scenario`` None) and the true reduced inertia."""
    from mujoco import sysid

    from wmr import model as M
    from wmr.plants import nominal_robot

    require()
    own = scenario is None and truth is not None
    prob = problem(log, truth if own else scenario, params)
    params = parameters(prob, perturb)
    rep = Replay(prob)
    before = _rms(rep, prob, params)
    x0 = params.as_vector()
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
        opt, result = sysid.optimize(
            params,
            rep.residual_fn,
            optimizer="mujoco",
            verbose=False,
            max_iters=MAX_ITERS,
            output=buf,
            eps=FD_STEP,
            x_scale=np.abs(x0),
        )
    residuals, _, _ = rep.residual_fn(opt.as_vector(), opt)
    if not np.all(np.isfinite(np.concatenate(residuals))) or np.any(
        np.concatenate(residuals) == DIVERGED_RESIDUAL
    ):
        raise ConfigError(
            "model: the fitted MJCF model's replay of the log diverges; check the start "
            "scenario (--scenario) against the robot that wrote the log"
        )
    jac = np.asarray(result.jac)
    _, half = sysid.calculate_intervals(residuals, jac, alpha=1.0 - LEVEL)
    x = opt.as_vector()
    sens = np.linalg.norm(jac, axis=0) * np.abs(x) * 0.01 / math.sqrt(jac.shape[0])
    after = _rms(rep, prob, opt)
    model = prob.build(opt)
    names = prob.names
    est = {n: float(opt[n].value[0]) for n in names}
    true = None
    if own:
        true = dict(prob.nominal)
    iterations = len(result.extras.get("objective", [])) if hasattr(result, "extras") else 0
    return MjcfFit(
        name=log.name,
        kind=prob.kind,
        scenario=prob.scenario.name
        if scenario is not None
        else "the run's own"
        if own
        else "the paper robot",
        perturb=float(perturb),
        names=names,
        estimate=est,
        initial={n: float(params[n].value[0]) for n in names},
        bounds={n: (float(params[n].min_value[0]), float(params[n].max_value[0])) for n in names},
        half_width={n: float(h) for n, h in zip(names, half, strict=True)},
        nominal=dict(prob.nominal),
        true=true,
        reduced=M.reduced_inertia(model),
        true_reduced=nominal_robot(truth.robot) if truth is not None else None,
        sensitivity={n: float(v) for n, v in zip(names, sens, strict=True)},
        rms={k: {"start": before[k], "fit": after[k]} for k in before},
        units={n: PARAMETERS[n].unit for n in names},
        iterations=iterations,
        samples=len(log.t),
    )


__all__ = ["PARAMETERS", "MjcfFit", "fit", "problem", "require", "start_scenario", "sysid_missing"]
