"""Baseline controllers, built in beside the paper's (``controller.kind``): each a
:class:`wmr.api.Controller` registered in :data:`wmr.control.paper_controller.CONTROLLERS`, usable
by name from a scenario on both plants and in batches, and parameterized by
``[controller.params]`` (validated by its frozen params dataclass).

* ``"lqr"`` (:mod:`wmr.baselines.lqr`): discrete LQR on the channel error states;
* ``"smc"`` (:mod:`wmr.baselines.smc`): sliding-mode control with a boundary layer;
* ``"adrc"`` (:mod:`wmr.baselines.adrc`): linear ADRC, the ESO with its standard law;
* ``"mpc"`` (:mod:`wmr.baselines.mpc`): constrained MPC, a QP solved by OSQP (the ``mpc``
  extra) at a lower rate, with the torque and wheel-speed limits as constraints;
* ``"policy"`` (:mod:`wmr.baselines.policy`): a learned policy, a Stable-Baselines3 model
  trained on the Gymnasium face (the ``rl`` extra), loaded from its file.

In trajectory mode every channel baseline's velocity loop is fed by the kinematic LQR of
:mod:`wmr.baselines.kinematic` (the paper's cascade structure).
"""

from __future__ import annotations

from wmr.baselines.adrc import ADRCController
from wmr.baselines.lqr import LQRController
from wmr.baselines.mpc import MPCController
from wmr.baselines.policy import PolicyController
from wmr.baselines.smc import SMCController

#: Baselines by ``controller.kind``.
BASELINES = {
    "lqr": LQRController,
    "smc": SMCController,
    "adrc": ADRCController,
    "mpc": MPCController,
    "policy": PolicyController,
}


def check_params(kind: str, table) -> None:
    """ConfigError (one line, naming the field) unless ``table`` is valid for ``kind``."""
    from wmr.baselines.base import params_of

    params_of(kind, BASELINES[kind].Params, table)
