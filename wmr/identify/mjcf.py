"""``wmr identify --model mjcf``: MuJoCo's own system identification (``mujoco.sysid``).

mujoco 4.0.1 ships the ``mujoco.sysid`` package, but its dependencies (tabulate, plotly,
jinja2, absl-py, pyyaml, colorama) come only with the extra ``mujoco[sysid]``, which wmr's
optional extra ``identify`` brings (``pip install 'wmr[identify]'``). Without them the
package imports as an empty shell (its ``__init__`` swallows the ModuleNotFoundError), so
availability is judged by its optimizer, not by ``import mujoco.sysid``.

The fit itself (chassis mass, yaw inertia, tyre friction and motor constants by
``mujoco.sysid.optimize`` on rollouts of the compiled MJCF against a log) is not implemented
yet: with the extra present, ``--model mjcf`` says so in one line, as it does without it.
"""

from __future__ import annotations

import importlib

from wmr.errors import ConfigError

EXTRA = "identify"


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
    raise ConfigError(
        "model: 'mjcf' (the mujoco.sysid fit) is not implemented in this version; "
        "use --model reduced"
    )
