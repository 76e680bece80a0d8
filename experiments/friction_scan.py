"""The force law against grain friction: d1 and k/m at grain-grain mu = 0.1 to 1.

    python experiments/friction_scan.py [--seeds 1 2 3] [--speeds 8] [--out DIR] [--quick]

Only bed.friction changes; walls and projectile keep their 0.5 (bed2d's friction
mixing makes each contact act with exactly its configured coefficient).
Resumable: finished drops in --out are reused.
"""

from _scan import scan

if __name__ == "__main__":
    scan("bed.friction", values=(0.1, 0.3, 0.5, 1.0), quick_values=(0.3, 0.8), doc=__doc__)
