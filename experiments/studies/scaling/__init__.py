"""The 2D scaling study of experiments/studies/scaling/run.py: settings, sweeps, power laws, tables and figures."""
