"""``python -m wmr.cli``: the ``wmr`` command."""

import sys

from wmr.cli import main

if __name__ == "__main__":  # importing it (the docs' module scan does) runs nothing
    sys.exit(main())
