#!/usr/bin/env python
"""The disturbance-rejection study (thin wrapper of ``wmr study rejection``).

    python scripts/rejection_study.py [--out DIR] [--plants ideal,mujoco] [--quick] [--force]

Sweeps the disturbance frequency 0.05-50 Hz for each observer (dob, none, tde, eso) on each
plant, measures the steady velocity ripple and estimation error by sinusoid fits and plots them
against the analytic curves; also runs the measurement-noise study. See wmr.studies.
"""

from __future__ import annotations

import sys

from wmr import cli


def main(argv: list[str] | None = None) -> int:
    return cli.main(["study", "rejection", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
