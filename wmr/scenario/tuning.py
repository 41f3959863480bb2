"""The tuned controller parameters: well-damped gains and a fast DOB.

Shared by the tuned presets (:mod:`wmr.scenario.presets`) and every study (:mod:`wmr.studies`). They
live below both so that the studies need not import the presets, which list the study
scenarios in their catalogue (no import circle).
"""

from __future__ import annotations

from wmr.scenario.params import PAPER_ROBOT, Gains, ObserverParams

# Tuned gains: nominal loops at wn = 0.8 rad/s (v) and 0.6 rad/s (omega), of the order of the
# paper's own natural frequencies (0.62 and 0.84 rad/s), with damping ratio 0.7 instead of the
# paper's 0.05 and 0.07.
# They are limited by traction and motor torque, not by the method: the paper's I = 5 kg m^2 on
# a 0.306 m track needs ~16 N per wheel for 1 rad/s^2 of yaw acceleration, a wheel carries
# ~43 N of normal load (mu = 1), and the motors are limited to 1.5 N m (models/README.md).
# The initial torque is kd e'(0): with these gains the largest wheel torque of every tuned preset
# stays below 1.3 N m (docs/scenarios.md "Presets"). The observer is ~25x faster than the loop.
TUNED_GAINS = Gains.from_bandwidth(PAPER_ROBOT.inertia, wn=(0.8, 0.6), zeta=0.7)
TUNED_OBSERVER = ObserverParams(kind="dob", gamma=(20.0, 20.0))
