"""The 2D scaling study of experiments/scaling.py: settings, sweeps, power laws, tables and figures."""
