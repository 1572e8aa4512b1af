"""The single entry point of the Dagster project: `dagster dev` and `dagster asset materialize -m workflows.definitions`."""

import dagster as dg

from assets import demo


@dg.definitions
def defs() -> dg.Definitions:
    return dg.Definitions(assets=dg.load_assets_from_modules([demo]))
