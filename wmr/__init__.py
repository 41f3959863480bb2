"""wmr: disturbance-observer control of a differential-drive wheeled mobile robot.

The paper's ideal model and a MuJoCo contact-physics plant, driven by one closed loop.
"""

__version__ = "0.1.0"
