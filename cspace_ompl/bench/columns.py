"""The columns of the benchmark result CSVs, in order, each with its meaning and unit."""

from __future__ import annotations

__all__ = ["COMPLETENESS_COLUMNS", "COMPLETENESS_DOC", "MBM_COLUMNS", "MBM_DOC"]

#: Columns of the completeness CSV, in order (units in :data:`COMPLETENESS_DOC`).
COMPLETENESS_COLUMNS: tuple[str, ...] = (
    "problem", "planner", "approx", "bound", "resolution", "step", "predicted_resolution",
    "below_predicted_step", "free_connected", "outer_connected", "trials", "seeds", "found",
    "success_rate", "not_certified", "invalid_rate", "colliding", "median_time",
    "median_time_found", "free_fraction", "occupied_fraction", "unknown_fraction", "map_queries",
    "map_time", "plan_queries_median", "plan_queries_total", "total_queries", "time_limit",
)

#: One line per completeness column: meaning and unit.
COMPLETENESS_DOC: dict[str, str] = {
    "problem": "problem name",
    "planner": "OMPL planner",
    "approx": "inner (FREE states, certified motions) | inner_walk (FREE states, motions inside "
              "FREE cells: the pure inner approximation) | outer | exact",
    "bound": "displacement bound of the map (global | joint | link); empty for exact",
    "resolution": "grid cells per joint N; empty for exact (no map)",
    "step": "largest grid step max_j (b_j - a_j) / N [rad or m]; empty for exact",
    "predicted_resolution": "N* beyond which the problem's clearance predicts completeness "
                            "(clearance_prediction); empty when the problem states no clearance",
    "below_predicted_step": "1 when N > N* (the step is below the clearance bound), else 0",
    "free_connected": "1 when face-adjacent FREE cells connect the start's and goal's cells "
                      "(grid_connects); empty for exact",
    "outer_connected": "1 when non-OCCUPIED cells (any shared boundary point) connect them; 0 "
                       "proves that no outer path exists; empty for exact",
    "trials": "planning runs",
    "seeds": "the seeds of the runs, space separated",
    "found": "runs that returned an exact solution path",
    "success_rate": "found / trials",
    "not_certified": "returned paths that FAIL the certified verification (verify())",
    "invalid_rate": "not_certified / found; empty when nothing was found",
    "colliding": "returned paths on which the verification found a configuration in collision",
    "median_time": "median planning time over all runs [s] (a failed run counts its time)",
    "median_time_found": "median planning time over the successful runs [s]",
    "free_fraction": "certified FREE fraction of the box volume",
    "occupied_fraction": "certified OCCUPIED fraction",
    "unknown_fraction": "UNKNOWN fraction",
    "map_queries": "distance queries spent building the map (once per resolution and bound)",
    "map_time": "map build time [s]",
    "plan_queries_median": "median distance queries per planning run (validity + motions)",
    "plan_queries_total": "distance queries of all planning runs",
    "total_queries": "map_queries + plan_queries_total",
    "time_limit": "planning time limit per run [s]",
}


#: Columns of the MotionBenchMaker CSV, in order.
MBM_COLUMNS: tuple[str, ...] = (
    "set", "problem", "request", "mode", "planner", "seed", "start_valid", "goal_valid", "skipped",
    "found", "time", "time_limit", "validity_checks", "motion_checks", "distance_queries",
    "certified", "colliding", "verify_reason", "verify_queries", "waypoints", "length",
    "wall_time", "note",
)

#: One line per MotionBenchMaker column: meaning and unit.
MBM_DOC: dict[str, str] = {
    "set": "problem folder name (e.g. table_pick_panda)",
    "problem": "problem number NNNN",
    "request": "request file name",
    "mode": "inner | outer | exact | baseline (OMPL RRTConnect, exact isValid, discrete motions)",
    "planner": "OMPL planner",
    "seed": "random seed of the run",
    "start_valid": "1 when the start is inside the joint limits and collision-free (exact check)",
    "goal_valid": "1 when the goal is inside the joint limits and collision-free (exact check)",
    "skipped": "1 when the problem was not planned because start or goal is invalid",
    "found": "1 when an exact solution path was returned",
    "time": "planning time [s]",
    "time_limit": "planning time limit [s]",
    "validity_checks": "state validity checks made by the planner",
    "motion_checks": "motion checks made by the planner",
    "distance_queries": "exact distance queries spent planning (excluding the verification)",
    "certified": "1 when the returned path passes the certified verification",
    "colliding": "1 when the verification found a configuration of the path in collision",
    "verify_reason": "the verification's reason (certified, collision ..., uncertifiable ...)",
    "verify_queries": "distance queries spent by the verification",
    "waypoints": "states of the returned path",
    "length": "path length: sum of the Euclidean norms of the segments' joint offsets [rad]",
    "wall_time": "wall time of the whole run: setup, planning, verification [s]",
    "note": "why a problem was skipped or no path was returned",
}
