"""Run-status codes of a sample, one table for single runs and ensembles.

A single run (``vtcd run``) stores ``run_status`` with the codes 0 and 1; an ensemble store uses
the whole table: -1 for a sample not run yet, 2 and 3 for failures of the sample or of its batch
(the message in ``run_message``). :func:`status_attrs` gives the variable's attributes (CF
``flag_values`` / ``flag_meanings``) so that both write the same description.
"""

from __future__ import annotations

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


def status_attrs(codes=tuple(STATUS_CODES)) -> dict:
    """Attributes of a ``run_status`` variable holding the given codes of :data:`STATUS_CODES`."""
    codes = [int(c) for c in codes]
    return {"long_name": "run status", "units": "1", "flag_values": codes,
            "flag_meanings": " ".join(STATUS_CODES[c].replace(" ", "_") for c in codes)}


def status_line() -> str:
    """The table as one line, e.g. for a store attribute."""
    return "; ".join(f"{k} {v}" for k, v in STATUS_CODES.items())
