"""The planner's error type, in a module of its own so that every planner module can raise it."""

from __future__ import annotations


class PlanningError(ValueError):
    """A fetch cannot be planned: unknown part, bad start state, unreachable pose, broken limit."""
