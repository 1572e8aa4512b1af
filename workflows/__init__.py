"""The Dagster code location of the DexBEV platform (`workflows.definitions`)."""
