"""Datasets: the canonical episode store, sources (LeRobot, MCAP, sim), calibration import,
ingestion, the BEV cache, the torch loader and LeRobot export (docs/data.md)."""
