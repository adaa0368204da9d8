"""Experiment suite: CLI (``python -m experiments.run``), presets, reports."""
