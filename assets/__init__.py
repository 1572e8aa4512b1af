"""Dagster software-defined assets of the DexBEV platform: thin wrappers over the `dexbev` library."""
