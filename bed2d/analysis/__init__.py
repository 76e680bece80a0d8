"""The force-law decomposition of Katsuragi & Durian (2007) on recorded drops.

Works on recorded trajectories only (numpy and scipy; no pymunk), so it can be
pointed at runs made elsewhere. The recipe (the paper, Fig. 3), one module a step:

1. :mod:`.fixed_depths`: at fixed depths z_i, a + g = F_i/m + v^2/d1, fitted jointly
   with one d1 for all depths, and each depth on its own to see whether d1 drifts;
2. :mod:`.collapse`: with that d1, F(z)/m = a + g - v^2/d1 along every trajectory
   should collapse onto one curve of depth alone: k|z| and the d = (d0^2 H)^(1/3) form;
3. :mod:`.consequences`: t_stop(v0), the jump in a at stoppage against final depth,
   d(H) and d(v0), and the final depth the fitted law predicts;
4. :mod:`.resampling`: errors from a bootstrap over drops and over bed realizations;
5. :mod:`.transient`: the entry transient of each drop (the speed it keeps, its peak);
6. :mod:`.closure`: laws (their forms in :mod:`.laws`) fitted on the kinetic energy against
   depth from the surface, integrated back from each impact speed: how well each gives back the drops;
7. :mod:`.result`: :func:`analyze` and the :class:`ForceLawResult`; :mod:`.trends`
   turns a result into the pass/fail checks of ``bed2d check``.

:mod:`.forcelaw` is the law itself: its exact solution and synthetic drops. :mod:`.intrusion` reads the
law directly from intruders driven at constant speed (``drop.drive = "constant_speed"``): the force map
F(z, v) over beds, its quasi-static slope and its v^2 coefficient.
"""

from . import forcelaw
from .collapse import collapse_samples, fit_linear_friction
from .consequences import Consequences, LineFit, StopTimes
from .drops import AnalysisError, AnalysisOptions, DropData, drop_data
from .fixed_depths import (DepthPoints, DepthScatter, depth_drift, depth_drift_interval, depth_scatter,
                           joint_fit, per_depth_fits, widest_error)
from .resampling import (MIN_REALIZATIONS, PooledFit, mean_over_realizations, paired_depth_changes, pooled_ratios,
                         resamples, standard_error)
from .result import PAPER_3D, DepthCoefficient, ForceLawResult, analyze

__all__ = ["AnalysisError", "AnalysisOptions", "Consequences", "DepthCoefficient", "DepthPoints", "DepthScatter",
           "DropData", "ForceLawResult", "LineFit", "MIN_REALIZATIONS", "PAPER_3D", "PooledFit", "StopTimes",
           "analyze", "collapse_samples", "depth_drift", "depth_drift_interval", "depth_scatter", "drop_data",
           "fit_linear_friction", "forcelaw", "joint_fit", "mean_over_realizations", "paired_depth_changes",
           "per_depth_fits", "pooled_ratios", "resamples", "standard_error", "widest_error"]
