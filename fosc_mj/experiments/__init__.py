"""Experiments built from many runs: `stress` (sweeps), `tune` (Optuna studies) and `report` (the
docs' generated tables).
"""
