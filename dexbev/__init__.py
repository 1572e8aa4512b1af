"""DexBEV: spatially and temporally aligned 3D inputs and BEV images for generalisable robot policies.

``dexbev`` is the pure library (it never imports Dagster); ``assets/`` and ``workflows/`` in the
repository wrap it as a Dagster project.
"""

import os

# Headless MuJoCo rendering (Mesa's EGL without a GPU) unless the user chose otherwise. It must be
# set before mujoco is imported anywhere, so it lives in the package's first import.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
