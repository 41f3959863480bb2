"""What the loop holds a controller to (:mod:`wmr.loop`): its signals, its torques, and the
error that ends a run when it raises or misbehaves (docs/design.md "Architecture and seams": a run
ends completed,
diverged, or with a one-line PluginError naming the plug-in and the step)."""

from __future__ import annotations

from wmr.control.plugin_values import numbers, shown, what
from wmr.errors import ConfigError, DivergedError, PluginError, WmrError


def name_of(controller) -> str:
    """The controller's ``name``, or its class's name."""
    return getattr(controller, "name", "") or type(controller).__name__


def label(controller) -> str:
    """The name as messages quote it."""
    return repr(name_of(controller))


def is_builtin(controller) -> bool:
    from wmr.control.paper_controller import PaperController

    return type(controller) is PaperController


def controller_error(controller, k: int, dt: float, exc: BaseException) -> BaseException:
    """The error that ends a run whose controller raised ``exc`` (any of
    :data:`wmr.control.plugin_values.FAULTS`: ``sys.exit()`` too) at step ``k``:

    * a PluginError (an observer or law plug-in inside the paper controller), with the step;
    * another WmrError as it is from the built-in controller; from a plug-in, as a PluginError
      naming it and the step;
    * from the built-in controller, arithmetic on values gone bad (overflow, a math domain
      error: ArithmeticError, ValueError): the run diverged; any other exception is a bug and
      propagates as it is;
    * from a plug-in, a PluginError naming it and the step."""
    where = f"at step {k} (t = {k * dt:.6g} s)"
    if isinstance(exc, PluginError):
        return exc if " at step " in str(exc) else PluginError(f"{exc} {where}")
    builtin = is_builtin(controller)
    if isinstance(exc, WmrError):
        return exc if builtin else PluginError(f"controller: {label(controller)} {where}: {exc}")
    if builtin:
        if isinstance(exc, (ArithmeticError, ValueError)):
            return DivergedError(k * dt, k, f"{type(exc).__name__} in the controller: {exc}")
        return exc
    return PluginError(
        f"controller: {label(controller)} raised {type(exc).__name__} {where}: {what(exc)}"
    )


def metadata_error(controller, exc: BaseException) -> PluginError:
    """The error of a controller whose ``metadata()`` raised ``exc`` (sys.exit() too: the line
    says ``sys.exit(3)``) or returned what JSON cannot hold (``exc``: JSON's error)."""
    return PluginError(
        f"controller: {label(controller)}.metadata() must return a JSON-serializable dict of "
        f"finite values: {what(exc)}"
    )


def signals_of(controller, label: str) -> tuple[str, ...]:
    """The controller's ``signals`` (optional): names, with ``bind`` and ``record`` to go."""
    if controller is None:
        return ()
    signals = getattr(controller, "signals", ())
    if (
        isinstance(signals, str)
        or not isinstance(signals, (tuple, list))
        or not all(isinstance(n, str) and n for n in signals)
    ):
        raise PluginError(
            f"controller: {label}.signals must be a tuple of signal names, got {signals!r}"
        )
    if signals and not (
        callable(getattr(controller, "bind", None))
        and callable(getattr(controller, "record", None))
    ):
        raise PluginError(
            f"controller: {label} declares signals but has no bind() and "
            f"record() (subclass wmr.api.Controller)"
        )
    return tuple(signals)


def channels_out(controller, label: str) -> bool:
    """Whether ``controller`` returns channel forces (``outputs = "channels"``) rather than
    wheel torques (``"wheels"``, the default: :attr:`wmr.api.Controller.outputs`);
    PluginError for another value."""
    from wmr.api import OUTPUTS

    outputs = getattr(controller, "outputs", OUTPUTS[0])
    if not isinstance(outputs, str) or outputs not in OUTPUTS:
        raise PluginError(
            f"controller: {label}.outputs must be one of "
            f"{', '.join(map(repr, OUTPUTS))}, got {outputs!r}"
        )
    return outputs == "channels"


def check_modes(controller, mode: str, label: str) -> None:
    """ConfigError naming ``controller.kind`` and the modes ``controller`` declares
    (:attr:`wmr.api.Controller.modes`, default both) when ``mode`` is not among them;
    PluginError for a declaration that is not a tuple of modes."""
    from wmr.api import ALL_MODES

    modes = getattr(controller, "modes", ALL_MODES)
    if (
        isinstance(modes, str)
        or not isinstance(modes, (tuple, list))
        or not modes
        or not all(isinstance(m, str) and m in ALL_MODES for m in modes)
    ):
        raise PluginError(
            f"controller: {label}.modes must be a non-empty tuple of "
            f"{', '.join(map(repr, ALL_MODES))}, got {modes!r}"
        )
    if mode not in modes:
        raise ConfigError(
            f"controller.kind: {label} supports mode {' and '.join(map(repr, modes))}, "
            f"not this scenario's mode {mode!r}"
        )


#: How :func:`checked_torques` names what a controller must return, by ``channels``.
EXPECTED = {False: "(tau_r, tau_l) [N m]", True: "(tau_v [N], tau_w [N m])"}


def checked_torques(
    tau, label: str, k: int, dt: float, channels: bool = False
) -> tuple[float, float]:
    """A plug-in's ``compute`` result as two finite floats, or PluginError naming it. Two
    numbers as every plug-in return is held to (:func:`wmr.control.plugin_values.numbers`): wheel
    torques, or with ``channels`` the channel forces (the message names which)."""
    try:
        tau_r, tau_l = numbers(tau, 2)
    except (TypeError, ValueError, OverflowError):
        raise PluginError(
            f"controller: {label} returned {shown(tau)} at step {k} (t = {k * dt:.6g}"
            f" s); expected two numbers {EXPECTED[channels]}"
        ) from None
    if tau_r - tau_r != 0.0 or tau_l - tau_l != 0.0:
        raise PluginError(
            f"controller: {label} returned a non-finite {'force' if channels else 'torque'} "
            f"({tau_r!r}, {tau_l!r}) at step {k} (t = {k * dt:.6g} s)"
        )
    return tau_r, tau_l
