"""The controllers ``wmr evaluate`` scores (*contestants*): what each changes in a task's
scenario.

A contestant is a name and the scenario fields it sets: ``[controller]`` (kind, params,
anti-windup), the gains, ``[observer]``, the tracking law and the plug-in path. Everything
else (reference, plant, disturbance, condition, actuator) is the task's. A CONTROLLER of the
command line is, in this order (:func:`resolve`):

* a built-in name (:data:`BUILTINS`): the paper's controller with its DOB (``paper-dob``, the
  tuned presets' saturation-aware eq. 22), without an observer (``paper-no-dob``), and the
  baselines of :mod:`wmr.baselines` with their default ``[controller.params]`` (``lqr``,
  ``smc``, ``adrc``, ``mpc``);
* ``package.module:ClassName``: a :class:`wmr.api.Controller` plug-in as ``controller.kind``,
  imported from the current directory or ``sys.path`` (:mod:`wmr.control.plugins`);
* ``path/to/file.py:ClassName``: the same, imported from that file's directory;
* ``path/to/scenario.toml``: the controller of a scenario file (its ``[controller]``,
  ``[observer]`` and gains, with its plug-ins beside it: e.g. examples/lookahead_law.toml's
  look-ahead tracking law), named by the scenario's ``name``.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, replace
from pathlib import Path

from wmr.baselines import BASELINES
from wmr.control.plugins import is_plugin
from wmr.errors import ConfigError
from wmr.scenario import Scenario
from wmr.scenario.params import ControllerParams, Gains, ObserverParams, TrackingParams
from wmr.scenario.tuning import TUNED_GAINS, TUNED_OBSERVER

_FILE_PLUGIN = re.compile(r"^(?P<file>.+\.py):(?P<cls>[A-Za-z_]\w*(\.[A-Za-z_]\w*)*)$")


@dataclass(frozen=True)
class Contestant:
    """A controller set-up, applied to every task's scenario by :meth:`apply`.

    Attributes:
        name: Its name in the table (unique among the contestants of one evaluation).
        spec: What the command line said (for the record).
        controller: The ``[controller]`` fields.
        observer: ``[observer]``; None keeps the task's (the tuned DOB).
        gains: The velocity-loop gains; None keeps the task's.
        tracking: The tracking law; None keeps the task's (eqs. 34-35, the path presets' rho).
        plugin_path: Directories its plug-ins are imported from.
    """

    name: str
    spec: str
    controller: ControllerParams
    observer: ObserverParams | None = None
    gains: Gains | None = None
    tracking: TrackingParams | None = None
    plugin_path: tuple[str, ...] = ()

    def apply(self, sc: Scenario) -> Scenario:
        """``sc`` with this contestant's controller. A baseline or plug-in controller takes no
        gains and no tracking law of the paper's (the task's are the paper controller's)."""
        changes = {"controller": self.controller, "plugin_path": self.plugin_path}
        if self.controller.kind != "paper":
            changes["gains"], changes["tracking"] = None, TrackingParams()
        for field in ("observer", "gains", "tracking"):
            if getattr(self, field) is not None:
                changes[field] = getattr(self, field)
        return replace(sc, **changes)


def _paper(name: str, observer: str) -> Contestant:
    from wmr.scenario.params import SATURATION_AWARE

    return Contestant(
        name,
        name,
        SATURATION_AWARE,
        observer=replace(TUNED_OBSERVER, kind=observer),
        gains=TUNED_GAINS,
    )


#: The built-in contestants, in the table's order.
BUILTINS: dict[str, Contestant] = {
    "paper-dob": _paper("paper-dob", "dob"),
    "paper-no-dob": _paper("paper-no-dob", "none"),
    # "policy" needs its model file: it takes part through a scenario .toml that names one
    **{
        kind: Contestant(kind, kind, ControllerParams(kind=kind))
        for kind in BASELINES
        if kind != "policy"
    },
}


def _from_toml(spec: str) -> Contestant:
    from wmr import scenario as S

    sc = S.load(spec)
    if sc.mode != "trajectory":
        raise ConfigError(
            f"controller: {spec!r} is a {sc.mode}-mode scenario; the suite's tasks track paths "
            f"(mode = 'trajectory')"
        )
    return Contestant(
        sc.name,
        spec,
        sc.controller,
        observer=sc.observer,
        gains=sc.gains,
        tracking=sc.tracking,
        plugin_path=sc.plugin_path,
    )


def resolve(spec: str) -> Contestant:
    """The contestant of the command-line word ``spec`` (module docstring); ConfigError
    naming the valid forms otherwise."""
    if spec in BUILTINS:
        return BUILTINS[spec]
    m = _FILE_PLUGIN.fullmatch(spec)
    # a file first: "ctl.py:Cls" is also a well-formed module path (package ctl, module py)
    if is_plugin(spec) and (m is None or not Path(m["file"]).is_file()):
        return Contestant(spec, spec, ControllerParams(kind=spec), plugin_path=(os.getcwd(),))
    if m is not None:
        path = Path(m["file"])
        if not path.is_file():
            raise ConfigError(f"controller: {spec!r}: no file {m['file']!r}")
        kind = f"{path.stem}:{m['cls']}"
        if not is_plugin(kind):
            raise ConfigError(f"controller: {spec!r}: {path.name!r} is not a module name")
        return Contestant(
            spec, spec, ControllerParams(kind=kind), plugin_path=(str(path.resolve().parent),)
        )
    if spec.endswith(".toml"):
        if not Path(spec).is_file():
            raise ConfigError(f"controller: {spec!r}: no such scenario file")
        return _from_toml(spec)
    raise ConfigError(
        f"controller: {spec!r} is not one of {', '.join(map(repr, BUILTINS))}, "
        f"'package.module:ClassName', 'file.py:ClassName' or a scenario .toml"
    )


def check(contestant: Contestant, sc: Scenario) -> None:
    """Build ``contestant``'s controller for the task scenario ``sc`` once (a plug-in that
    cannot be imported or rejects its parameters is a one-line PluginError now, before
    anything runs or is written)."""
    from wmr.control.paper_controller import make_controller
    from wmr.plants import nominal_robot

    run = contestant.apply(sc)
    make_controller(run, run.nominal.of(nominal_robot(run.robot)))


def resolve_all(specs) -> tuple[Contestant, ...]:
    """The contestants of ``specs`` (default: every built-in), names unique."""
    out = tuple(resolve(s) for s in specs) if specs else tuple(BUILTINS.values())
    seen = set()
    for c in out:
        if c.name in seen:
            raise ConfigError(f"controller: {c.name!r} given twice")
        seen.add(c.name)
    return out
