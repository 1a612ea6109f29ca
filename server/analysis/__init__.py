"""Analysis of stored sessions: trial measures, tables, M-vs-B tests and the HTML report.

- :func:`analyze` -- the whole pipeline (``impedance-lab analyze``): ``trials.csv``,
  ``summary.csv``, ``report.html`` and each session's ``report.html``;
- :func:`session_context`, :func:`trial_data`, :func:`iter_trial_data` -- a stored
  session's trials as ``server.metrics.TrialData``;
- :func:`compute_session` / :func:`compute_sessions` -- measures per session (processes);
  :func:`measure_task` -- the same as a ``server.cluster`` task, :func:`session_key`;
- :func:`aggregate` -- per participant, per group and the tests;
- :func:`render_report` -- the self-contained HTML page; :func:`study_table` -- as text.

Choices (trial window, start position, which TR, MI stride, tested population):
docs/analysis.md.
"""

from ._aggregate import GroupRow, StudySummary, aggregate
from ._compute import (
    DEFAULT_MI_STRIDE,
    AnalysisConfig,
    SessionResult,
    TrialRow,
    compute_session,
    compute_sessions,
    measure_task,
    session_key,
)
from ._errors import AnalysisInputError
from ._load import (
    CONDITION_OF_KIND,
    ExcludedTrial,
    Geometry,
    SessionContext,
    TrialLabels,
    iter_trial_data,
    open_store,
    read_trial_columns,
    session_context,
    trial_data,
)
from ._pipeline import REPORT_NAME, AnalysisOutput, analyze, resolve_sessions, write_report
from ._report import choose_trials, render_report
from ._tables import SUMMARY_COLUMNS, TRIAL_COLUMNS, write_summary_csv, write_trials_csv
from ._text import study_table

__all__ = [
    "CONDITION_OF_KIND",
    "DEFAULT_MI_STRIDE",
    "REPORT_NAME",
    "SUMMARY_COLUMNS",
    "TRIAL_COLUMNS",
    "AnalysisConfig",
    "AnalysisInputError",
    "AnalysisOutput",
    "ExcludedTrial",
    "Geometry",
    "GroupRow",
    "SessionContext",
    "SessionResult",
    "StudySummary",
    "TrialLabels",
    "TrialRow",
    "aggregate",
    "analyze",
    "choose_trials",
    "compute_session",
    "compute_sessions",
    "iter_trial_data",
    "measure_task",
    "open_store",
    "read_trial_columns",
    "render_report",
    "resolve_sessions",
    "session_context",
    "session_key",
    "study_table",
    "trial_data",
    "write_report",
    "write_summary_csv",
    "write_trials_csv",
]
