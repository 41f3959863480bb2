"""``python -m wmr.bench ARGS``: the same as ``wmr bench ARGS``."""

import sys

from wmr.bench.command import main

if __name__ == "__main__":  # not on import (the docs' module scan imports every module)
    sys.exit(main())
