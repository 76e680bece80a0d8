"""The force law against projectile density: d1 and k/m for a projectile 1.5 to 6 times as dense as the grains.

    python experiments/density_scan.py [--seeds 1 2 3] [--speeds 8] [--out DIR] [--quick]

In 2D the drag coefficient predicts d1 = (pi/4C) (rho_b/rho_A) D_b: d1 should grow
in proportion to the density. Resumable: finished drops in --out are reused.
"""

from _scan import scan

if __name__ == "__main__":
    scan("projectile.density", values=(3750.0, 7800.0, 15000.0), quick_values=(3750.0, 15000.0), doc=__doc__)
