"""The run-status codes of a sample (the one table in :mod:`vtcd.status`, shared with single
runs) and the ensemble's small helpers for counts and failure messages."""

from __future__ import annotations

import numpy as np

from vtcd.errors import VtcdError, one_line
from vtcd.status import (STATUS_BATCH_ERROR, STATUS_CODES, STATUS_NONFINITE,  # noqa: F401
                         STATUS_NOT_RUN, STATUS_OK, STATUS_SAMPLE_ERROR, status_attrs,
                         status_line)

RESERVED = ("sample", "run_status", "run_message", "run_time", "sample_checksum")
MESSAGE_CHARS = 200


def _check_count(name: str, value, what: str) -> None:
    if not _is_int(value) or value < 1:
        raise VtcdError(f"{name}={value!r} must be a positive integer ({what})")


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _one_line(exc: BaseException) -> str:
    """A failure's message on one line; a bug (not a VtcdError) keeps its type name."""
    text = one_line(exc)
    return text if isinstance(exc, VtcdError) else f"{type(exc).__name__}: {text}"


def _clip(text: str) -> str:
    return text if len(text) <= MESSAGE_CHARS else text[:MESSAGE_CHARS - 3] + "..."
