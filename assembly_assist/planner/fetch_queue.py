"""The fetch queue: which part the arm fetches next, from predicted steps and requests."""

from __future__ import annotations

PREDICTED, REQUESTED = 'prediction', 'request'


def queue_fetches(queue: list, parts: list, source: str, supersede: bool) -> tuple:
    """The fetch queue after parts arrive from source (PREDICTED or REQUESTED); what it dropped.

    Entries are (part, source). With supersede, a predicted step replaces the predicted fetches
    still waiting: each prediction is of the person's next step only, so the older ones are stale
    by the time the arm is free. Requested fetches are never dropped.
    """
    replaces = supersede and source == PREDICTED
    dropped = [part for part, origin in queue if replaces and origin == PREDICTED]
    kept = [(part, origin) for part, origin in queue if not (replaces and origin == PREDICTED)]
    return kept + [(part, source) for part in parts], dropped
