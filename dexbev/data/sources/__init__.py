"""Readers that turn a source (a LeRobot folder, MCAP logs, generated sim demos) into canonical episodes."""
