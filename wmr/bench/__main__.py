"""``python -m wmr.bench ARGS``: the same as ``wmr bench ARGS``."""

import sys

from wmr.bench.command import main

sys.exit(main())
