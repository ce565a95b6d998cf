"""Recording: the schema shared with analysis, the Sink protocol and its in-memory, DuckDB, Rerun and fan-out sinks.

``RerunSink`` lives in ``biplab.record.rerun_sink`` and is not imported here (rerun is heavy and analysis, which
imports this package, never needs it).
"""

from biplab.record.batch import Checkpoint, EpisodeBatch, RunInfo
from biplab.record.duckdb_sink import (
    DatabaseLockedError,
    DuckDBSink,
    NotADatabaseError,
    SchemaVersionError,
    UnwritablePathError,
    connect_readonly,
)
from biplab.record.schema import SCHEMA_VERSION, TABLES, schema_markdown
from biplab.record.sinks import (
    DuplicateRowsError,
    FanOutSink,
    MemorySink,
    RecordError,
    RunExistsError,
    RunStateError,
    Sink,
    UnknownRunError,
)

__all__ = [
    "SCHEMA_VERSION", "TABLES", "schema_markdown", "RunInfo", "Checkpoint", "EpisodeBatch", "Sink", "MemorySink", "DuckDBSink",
    "FanOutSink", "connect_readonly", "RecordError", "RunExistsError", "RunStateError", "DuplicateRowsError",
    "NotADatabaseError", "DatabaseLockedError", "SchemaVersionError", "UnwritablePathError", "UnknownRunError",
]
