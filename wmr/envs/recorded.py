"""The controllers an environment does not drive but the loop records: the one passed as
``controller=`` (torque mode: its signals and metadata) or the residual's base controller,
whose ``applied`` hook the environment calls as the loop would."""

from __future__ import annotations

from wmr.control.checks import metadata_error
from wmr.control.plugin_values import FAULTS


class Recorder:
    """What the loop sees of a controller it does not drive: its signals and metadata. Looked
    up at every call, since a controller may build its ``record`` in ``reset``."""

    name = "agent"

    def __init__(self, controller=None, meta: dict | None = None):
        self.controller = controller
        self.signals = tuple(getattr(controller, "signals", ()))
        self._meta = meta

    def bind(self, arrays) -> None:
        self.controller.bind(arrays)

    def record(self, j: int) -> None:
        self.controller.record(j)

    def metadata(self) -> dict:
        if self._meta is not None:
            return self._meta
        meta = getattr(self.controller, "metadata", None)
        return meta() if meta is not None else {"name": type(self.controller).__name__}


def metadata_of(controller) -> dict:
    """``controller.metadata()`` (its class name without one); what it raises, as
    :func:`wmr.trace.finish.metadata` says it."""
    meta = getattr(controller, "metadata", None)
    if meta is None:
        return {"name": type(controller).__name__}
    try:
        return meta()
    except FAULTS as exc:  # sys.exit() too
        raise metadata_error(controller, exc) from None


def applied_hook(controller):
    """``controller.applied``, or None for the protocol's no-op (not worth a call per step)."""
    from wmr.api import Controller

    applied = getattr(controller, "applied", None)
    if applied is None or (
        getattr(type(controller), "applied", None) is Controller.applied
        and "applied" not in vars(controller)
    ):
        return None
    return applied
