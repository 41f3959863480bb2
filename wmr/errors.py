"""Error hierarchy of wmr.

Every error a user can cause by bad input is a :class:`WmrError`. The CLI prints its message on
one line and exits with status 2; messages name the offending field and, where there is a finite
set, the valid choices.
"""

from __future__ import annotations


class WmrError(Exception):
    """Base class of every error wmr raises on purpose."""


class ConfigError(WmrError, ValueError):
    """A parameter, scenario field or file is invalid. The message names the field."""


class BackendError(WmrError, RuntimeError):
    """No usable OpenGL backend for off-screen rendering."""


class OutputExistsError(WmrError, FileExistsError):
    """The output directory holds results; pass ``--force`` to overwrite them."""
