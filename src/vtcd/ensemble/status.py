"""Run-status codes of a sample, shared by single runs and ensembles, and small helpers.

A single run (``vtcd run``) stores ``run_status(sample)`` with the codes 0 and 1; an ensemble
store uses the whole table: -1 for a sample not run yet, 2 and 3 for failures of the sample or
of its batch (the message in ``run_message``). :func:`status_attrs` gives the variable's
attributes (CF ``flag_values`` / ``flag_meanings``) so that both write the same description.
"""

from __future__ import annotations

import numpy as np

from vtcd.errors import VtcdError, one_line

STATUS_NOT_RUN = -1
STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_SAMPLE_ERROR = 2
STATUS_BATCH_ERROR = 3
STATUS_CODES = {
    STATUS_NOT_RUN: "not run",
    STATUS_OK: "ok",
    STATUS_NONFINITE: "non-finite (diverged) response",
    STATUS_SAMPLE_ERROR: "the sample raised an exception",
    STATUS_BATCH_ERROR: "the runner raised for the whole batch",
}
RESERVED = ("sample", "run_status", "run_message", "run_time", "sample_checksum")
MESSAGE_CHARS = 200


def status_attrs(codes=tuple(STATUS_CODES)) -> dict:
    """Attributes of a ``run_status`` variable holding the given codes of :data:`STATUS_CODES`."""
    codes = [int(c) for c in codes]
    return {"long_name": "run status", "units": "1", "flag_values": codes,
            "flag_meanings": " ".join(STATUS_CODES[c].replace(" ", "_") for c in codes)}


def status_line() -> str:
    """The table as one line, e.g. for a store attribute."""
    return "; ".join(f"{k} {v}" for k, v in STATUS_CODES.items())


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
