"""DexBEV: spatially and temporally aligned 3D inputs and BEV images for generalisable robot policies.

``dexbev`` is the pure library (it never imports Dagster); ``assets/`` and ``workflows/`` in the
repository wrap it as a Dagster project.
"""

import logging
import os

# Headless MuJoCo rendering (Mesa's EGL without a GPU) unless the user chose otherwise. It must be
# set before mujoco is imported anywhere, so it lives in the package's first import.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

#: robosuite's notices about optional parts this project does not use, printed at every import.
ROBOSUITE_NOTICES = (
    "No private macro file found",
    "It is recommended to use a private macro file",
    "To setup, run:",
    "Could not import robosuite_models",
    "Could not load the mink-based whole-body IK",
)


def _robosuite_filter(record: logging.LogRecord) -> bool:
    """Keep robosuite's warnings and errors, less its install notices; drop its INFO lines (one per
    environment built). A filter on its logger, because robosuite resets the logger's level on import."""
    if record.levelno < logging.WARNING:
        return False
    return not str(record.msg).startswith(ROBOSUITE_NOTICES)


# Set up before robosuite is first imported (it logs its notices while importing), so once, here.
logging.getLogger("robosuite_logs").addFilter(_robosuite_filter)
