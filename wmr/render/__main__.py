"""``python -m wmr.render ARGS``: exactly ``wmr render ARGS``.

Its own module (not in ``wmr/render/__init__.py``) so that ``wmr.render`` never imports
``wmr.cli``, which imports ``wmr.render``: no import circle."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    """``python -m wmr.render ARGS``: exactly ``wmr render ARGS``."""
    from wmr import cli

    return cli.main(["render", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
