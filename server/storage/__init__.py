"""Per-session storage: a SQLite (WAL) database per session folder, and its exports.

- :class:`DataRoot` -- the data root: validated session paths, sessions,
  participants (pseudonymous codes; identities in a separate database), withdrawal.
- :class:`SessionStore` -- one session's database: reading, recovery.
- :class:`SessionWriter` -- batched writes off the loop; durable records.
- :func:`export_session` (in :mod:`server.storage.export`) -- csv, parquet, BIDS-style.

See ``docs/storage.md`` for the schema with units and the durability rules.
"""

from server.storage._errors import (
    DuplicateAnswerError,
    ParticipantExistsError,
    ParticipantNotFoundError,
    SessionExistsError,
    SessionIdError,
    SessionNotFoundError,
    SessionPathError,
    StorageSchemaError,
    StorageWriterError,
    WithdrawalConfirmationError,
)
from server.storage._identities import Identity
from server.storage._paths import (
    safe_join,
    validate_file_name,
    validate_participant_code,
    validate_session_id,
)
from server.storage._records import (
    SAMPLES_DROPPED,
    SESSION_RECOVERED,
    TRIAL_END,
    TRIAL_INTERRUPTED,
    TRIAL_START,
    WRITER_CLOSE,
    WRITER_OPEN,
    Answer,
    BlockProgress,
    ConnectionEvent,
    Event,
    InterruptedTrial,
    Model,
    ResumePoint,
    SessionInfo,
    SourceSettings,
    Trial,
)
from server.storage._root import DataRoot
from server.storage._schema import (
    ColumnSpec,
    StreamSchema,
    default_streams,
    emg_schema,
    features_schema,
    state_schema,
)
from server.storage._store import SessionStore
from server.storage._tables import TABLES
from server.storage._write_settings import (
    INSILICO_WRITES,
    LIVE_WRITES,
    WriteSettings,
    write_settings,
)
from server.storage._writer import SampleBatch, SessionWriter, WriterStats

__all__ = [
    "INSILICO_WRITES",
    "LIVE_WRITES",
    "SAMPLES_DROPPED",
    "SESSION_RECOVERED",
    "TABLES",
    "TRIAL_END",
    "TRIAL_INTERRUPTED",
    "TRIAL_START",
    "WRITER_CLOSE",
    "WRITER_OPEN",
    "Answer",
    "BlockProgress",
    "ColumnSpec",
    "ConnectionEvent",
    "DataRoot",
    "DuplicateAnswerError",
    "Event",
    "Identity",
    "InterruptedTrial",
    "Model",
    "ParticipantExistsError",
    "ParticipantNotFoundError",
    "ResumePoint",
    "SampleBatch",
    "SessionExistsError",
    "SessionIdError",
    "SessionInfo",
    "SessionNotFoundError",
    "SessionPathError",
    "SessionStore",
    "SessionWriter",
    "SourceSettings",
    "StorageSchemaError",
    "StorageWriterError",
    "StreamSchema",
    "Trial",
    "WithdrawalConfirmationError",
    "WriteSettings",
    "WriterStats",
    "default_streams",
    "emg_schema",
    "features_schema",
    "safe_join",
    "state_schema",
    "validate_file_name",
    "validate_participant_code",
    "validate_session_id",
    "write_settings",
]
