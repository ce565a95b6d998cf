"""Recording: the schema shared with analysis, the Sink protocol and its in-memory, DuckDB and fan-out sinks."""

from biplab.record.batch import EpisodeBatch, RunInfo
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
)

__all__ = [
    "SCHEMA_VERSION", "TABLES", "schema_markdown", "RunInfo", "EpisodeBatch", "Sink", "MemorySink", "DuckDBSink",
    "FanOutSink", "connect_readonly", "RecordError", "RunExistsError", "RunStateError", "DuplicateRowsError",
    "NotADatabaseError", "DatabaseLockedError", "SchemaVersionError", "UnwritablePathError",
]
