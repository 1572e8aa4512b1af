"""Spatial and temporal alignment of raw episodes into the BEV frame, and the alignment inspector (docs/data.md)."""
