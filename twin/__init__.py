"""Physics side of ameca-sim: the MuJoCo twin of the Ameca head, its behaviours and wear."""

import os

# EGL renders off-screen on machines without a display; must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")
