"""Benchmarks: completeness against resolution, MotionBenchMaker problem sets, OMPL benchmark logs.

Two experiments, each a plain-Python function returning one ``dict`` per CSV row:

* :func:`completeness_sweep` (``completeness.py``): success and invalid-path rates of grid
  planning on one problem against resolution, bound, approximation and planner;
  :func:`clearance_prediction` (``prediction.py``) gives the resolution beyond which the
  problem's known clearance predicts completeness (:mod:`.prediction`).
* :func:`mbm_sweep` (``mbm.py``): every ``requestNNNN.yaml`` of a MotionBenchMaker folder, planned
  in each requested mode plus the plain OMPL baseline (exact ``isValid``, discrete motion checks),
  every returned path verified by the certified check.

Both plan through ``runs.py`` (:func:`plan_run`: one :func:`cspace_ompl.planning.plan` call as a
:class:`Run`). ``commands.py`` wraps them as the ``cspace-ompl bench`` subcommands
(:func:`run_completeness`, :func:`run_mbm` with :class:`CompletenessOptions`, :class:`MbmOptions`
and :class:`Outputs`). Result files record what produced them (``provenance.py``): a header of
``# key: value`` comment lines (library versions, machine, date, the command) above an ordinary
CSV header (``tables.py``; columns and units in ``columns.py``); results can also be written as an
OMPL benchmark log (``ompl_log.py``) for Planner Arena, and drawn (``plots.py``). ``samplers.py``
holds random inputs the ``scripts/bench_*.py`` share.
"""

from __future__ import annotations

from ..versions import library_versions
from .columns import COMPLETENESS_COLUMNS, COMPLETENESS_DOC, MBM_COLUMNS, MBM_DOC
from .commands import (
                       CompletenessOptions,
                       MbmOptions,
                       Outputs,
                       completeness_command,
                       mbm_command,
                       run_completeness,
                       run_mbm,
)
from .completeness import COMPLETENESS_TABLE_HEADER, completeness_sweep, completeness_table_rows
from .mbm import BASELINE, BASELINE_MOTION, MBM_TABLE_HEADER, mbm_summary, mbm_sweep, validate_endpoints
from .ompl_log import (
                       OMPL_STATUS,
                       STATUS_EXACT,
                       STATUS_INVALID_GOAL,
                       STATUS_INVALID_START,
                       STATUS_TIMEOUT,
                       LogPlanner,
                       ompl_log_text,
                       ompl_log_to_database,
                       write_ompl_log,
)
from .plots import PREDICTION_LABEL, plot_completeness, plot_mbm
from .prediction import ClearancePrediction, clearance_prediction, grid_step
from .provenance import command_line, cpu_model, machine_info, provenance
from .runs import APPROXES, RUN_PROPERTIES, Run, parse_list, plan_run
from .samplers import random_free_segments
from .tables import csv_text, markdown_table, read_results_csv, text_table, write_csv

__all__ = ["APPROXES", "BASELINE", "BASELINE_MOTION", "COMPLETENESS_COLUMNS", "COMPLETENESS_DOC",
           "COMPLETENESS_TABLE_HEADER", "ClearancePrediction", "CompletenessOptions",
           "LogPlanner", "MBM_COLUMNS", "MBM_DOC", "MBM_TABLE_HEADER", "MbmOptions",
           "OMPL_STATUS", "Outputs", "PREDICTION_LABEL", "RUN_PROPERTIES", "Run", "STATUS_EXACT",
           "STATUS_INVALID_GOAL", "STATUS_INVALID_START", "STATUS_TIMEOUT",
           "clearance_prediction", "command_line", "completeness_command", "completeness_sweep",
           "completeness_table_rows", "cpu_model", "csv_text", "grid_step",
           "library_versions", "machine_info", "markdown_table", "mbm_command", "mbm_summary",
           "mbm_sweep", "ompl_log_text", "ompl_log_to_database", "parse_list", "plan_run",
           "plot_completeness", "plot_mbm", "provenance", "random_free_segments",
           "read_results_csv", "run_completeness", "run_mbm", "text_table", "validate_endpoints",
           "write_csv", "write_ompl_log"]
