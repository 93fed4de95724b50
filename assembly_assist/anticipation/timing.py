"""The timing model of a person in the simulation of assisted sessions (``simulation``).

Three durations, in seconds: ``connect``, one primary action (a connection); ``fetch``, a part the
person fetches themselves from storage; ``take``, a part taken from the staging tray or the
handover, within reach. A task file may set any of them (its optional ``timing:`` mapping,
``method.task.check_timing``); the command line may override them; the rest are the defaults.

The defaults, chosen before any simulation was run:

- ``connect`` = ``fetch`` = 44 s / 21 = 2.1 s. The shelf-game data (the paper's online study,
  data/shelf_game) gives each round's completion time; a round is 12 connections and 9 fetched
  parts, 21 actions, each one drag in the online game, so the median of the users' fastest rounds
  5 to 7 (44 s, 23 users) is split evenly over them. The split itself is an assumption: the data
  holds one total per round, so it cannot tell a connection's share from a fetch's.
- ``take`` = 1.1 s: Methods-Time Measurement (MTM-1) for reaching about 30 cm to an object
  in a known place, grasping it, moving it about 30 cm and releasing it: R30B 12.9 + G1A 2.0 +
  M30B 13.4 + RL1 2.0 = 30.3 TMU, at 0.036 s per TMU.

For comparison only (not used above): in the paper's online study the task took 66.9 s without
anticipation and 55.8 s with it (Nemlekar et al., ICRA 2021, Sec. VI).
"""
from __future__ import annotations

from dataclasses import dataclass

from assembly_assist.method.task import TIMING_KEYS, check_timing

DEFAULT_TIMING = {'connect': 2.1, 'fetch': 2.1, 'take': 1.1}


@dataclass(frozen=True)
class TimingModel:
    """Seconds a person takes for a connection, a part of their own fetching, a part handed."""

    connect: float
    fetch: float
    take: float

    def to_dict(self) -> dict:
        """The model as a mapping of ``TIMING_KEYS`` to seconds (for reports)."""
        return {key: getattr(self, key) for key in TIMING_KEYS}


def timing_model(task, overrides=None) -> TimingModel:
    """The timing of ``task``: the defaults, then its ``timing`` key, then ``overrides``.

    Parameters
    ----------
    task : method.task.Task
        Its ``timing`` mapping (checked when the task was loaded) takes precedence over the
        defaults.
    overrides : dict, optional
        Some of ``TIMING_KEYS`` to seconds, e.g. from the command line; ``None`` values are
        ignored.

    Returns
    -------
    TimingModel

    Raises
    ------
    method.task.TaskError
        If an override is not a positive finite number of seconds or names an unknown key.
    """
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    check_timing(given, 'timing override')
    return TimingModel(**{**DEFAULT_TIMING, **task.timing, **given})
