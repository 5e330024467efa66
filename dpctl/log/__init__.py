"""MCAP logs of runs: writing, reading, message schemas."""
