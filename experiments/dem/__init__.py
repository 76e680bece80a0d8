"""The soft-sphere DEM cross-check of experiments/dem_crosscheck.py (needs the ``dem`` extra)."""
