"""The soft-sphere DEM cross-check of experiments/studies/dem/run.py (needs the ``dem`` extra)."""
