"""The command-line layer: checks of train.py / evaluate.py overrides, and the `python -m
mmtorchrl.cli.<tool>` commands (ship, runlog, table, dp, draw, convert). No library module imports it."""
