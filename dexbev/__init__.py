"""DexBEV: spatially and temporally aligned 3D inputs and BEV images for generalisable robot policies.

``dexbev`` is the pure library (it never imports Dagster); ``assets/`` and ``workflows/`` in the
repository wrap it as a Dagster project.
"""

__version__ = "0.1.0"
