"""Analysis of a recorded biplab database: the paper's figures, its three workbooks, read-only SQL and a report.

Reads only the DuckDB file (through ``biplab.record.connect_readonly``); never imports the simulator, the agents,
vision, the experiment or Rerun. matplotlib and openpyxl are imported inside the functions that need them.
"""

from biplab.analysis.queries import VIEWS, AnalysisError, open_db, runs_frame

__all__ = ["AnalysisError", "VIEWS", "open_db", "runs_frame"]
