"""wmr: disturbance-observer control of a differential-drive wheeled mobile robot.

The paper's ideal model and a MuJoCo contact-physics plant, driven by one closed loop.
"""

import os

# Headless by default: MuJoCo (and dm_control, which probes GLFW on import) read MUJOCO_GL when
# they are first imported. A backend the user chose (osmesa, glfw, egl) is respected.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
