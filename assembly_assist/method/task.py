"""Task definitions: the action vocabulary of one assembly task (INTERFACES.md, Task definition).

The paper (Sec. III, Problem Formulation) splits a demonstration into primary actions, which only
the person can do (connections), and secondary actions, which a robot can do for them (fetching
parts). Each secondary action brings one part type.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from assembly_assist.interfaces import NOOP

#: The keys of a task's optional ``timing`` mapping, seconds a person takes (the simulation's
#: timing model, ``anticipation.timing``): a connection, a part they fetch themselves, a part
#: taken from the staging tray or the handover.
TIMING_KEYS = ('connect', 'fetch', 'take')


class TaskError(ValueError):
    """A task file is malformed or a token is not declared by the task."""


@dataclass(frozen=True)
class Task:
    """The declared vocabulary of a task.

    ``secondary_actions`` maps each secondary token to the part type it brings; a part type name
    is accepted wherever a secondary token is (it brings itself). The optional ``needs`` maps
    each primary action to the part types it needs (a sorted tuple), for events cut by what the
    connections need rather than by what was fetched (model option ``events_from: needs``).
    The optional ``timing`` maps some of ``TIMING_KEYS`` to seconds (``check_timing``).
    """

    name: str
    parts: tuple
    primary_actions: tuple
    secondary_actions: dict = field(hash=False)
    needs: dict = field(default_factory=dict, hash=False)
    timing: dict = field(default_factory=dict, hash=False)
    extra: dict = field(default_factory=dict, hash=False, compare=False)

    def __post_init__(self):
        if not self.name or not isinstance(self.name, str):
            raise TaskError('task: "name" must be a non-empty string')
        for key in ('parts', 'primary_actions'):
            values = getattr(self, key)
            if not values or len(set(values)) != len(values):
                raise TaskError(f'task {self.name}: "{key}" must be a non-empty list '
                                'without repeats')
        clash = set(self.primary_actions) & (set(self.secondary_actions) | set(self.parts))
        if clash:
            raise TaskError(f'task {self.name}: tokens declared both primary and secondary: '
                            f'{sorted(clash)}')
        for token, part in self.secondary_actions.items():
            if part not in self.parts:
                raise TaskError(f'task {self.name}: secondary action {token!r} brings '
                                f'undeclared part {part!r}')
        if NOOP in self.primary_actions or NOOP in self.secondary_actions:
            raise TaskError(f'task {self.name}: {NOOP} is reserved')
        for action, parts in self.needs.items():
            if action not in self.primary_actions:
                raise TaskError(f'task {self.name}: "needs" of undeclared primary action '
                                f'{action!r}')
            unknown = [p for p in parts if p not in self.parts]
            if unknown or not parts:
                raise TaskError(f'task {self.name}: primary action {action!r} needs '
                                f'undeclared parts {unknown}' if unknown else
                                f'task {self.name}: primary action {action!r} needs no part')
        check_timing(self.timing, f'task {self.name}')
        object.__setattr__(self, '_primary', frozenset(self.primary_actions))
        object.__setattr__(self, '_brings', dict(self.secondary_actions,
                                                 **{p: p for p in self.parts}))

    def is_primary(self, token):
        """True if ``token`` is a declared primary action."""
        return token in self._primary

    def is_secondary(self, token):
        """True if ``token`` is a declared secondary action or a part type."""
        return token in self._brings

    def part_of(self, token):
        """The part type a secondary token (or part type name) brings."""
        if token in self._brings:
            return self._brings[token]
        raise TaskError(f'task {self.name}: {token!r} is not a declared secondary action '
                        'or part type')

    def check_token(self, token):
        """Raise TaskError unless ``token`` is declared (primary, secondary or part type)."""
        if not (self.is_primary(token) or self.is_secondary(token)):
            raise TaskError(f'undeclared token {token!r} (task {self.name})')

    def to_dict(self):
        """The task as the mapping of its YAML file."""
        data = dict(self.extra, name=self.name, parts=list(self.parts),
                    primary_actions=list(self.primary_actions),
                    secondary_actions=dict(self.secondary_actions))
        if self.needs:
            data['needs'] = {a: list(p) for a, p in self.needs.items()}
        if self.timing:
            data['timing'] = dict(self.timing)
        return data


def check_timing(timing, where):
    """Raise TaskError unless ``timing`` maps some of ``TIMING_KEYS`` to positive finite seconds.

    ``where`` starts the message (e.g. ``'task shelf_game'``, ``'--take-time'``).
    """
    if not isinstance(timing, dict):
        raise TaskError(f'{where}: "timing" must map {"/".join(TIMING_KEYS)} to seconds')
    unknown = sorted(set(timing) - set(TIMING_KEYS))
    if unknown:
        raise TaskError(f'{where}: unknown timing keys {unknown} (use {", ".join(TIMING_KEYS)})')
    for key, value in timing.items():
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or value <= 0):
            raise TaskError(f'{where}: timing {key} must be a positive number of seconds '
                            f'(got {value!r})')


def task_from_dict(data, source='<task>'):
    """Build a Task from the mapping of a task file; errors name ``source``."""
    if not isinstance(data, dict):
        raise TaskError(f'{source}: a task file must be a mapping')
    missing = [k for k in ('name', 'parts', 'primary_actions', 'secondary_actions')
               if k not in data]
    if missing:
        raise TaskError(f'{source}: missing keys {missing}')
    secondary = data['secondary_actions']
    if not isinstance(secondary, dict):
        raise TaskError(f'{source}: "secondary_actions" must map token -> part type')
    for key in ('parts', 'primary_actions'):
        if not isinstance(data[key], list) or not all(isinstance(v, str) for v in data[key]):
            raise TaskError(f'{source}: "{key}" must be a list of strings')
    needs = data.get('needs', {})
    if not isinstance(needs, dict) or not all(isinstance(v, list) for v in needs.values()):
        raise TaskError(f'{source}: "needs" must map primary action -> list of part types')
    timing = data.get('timing', {})
    if not isinstance(timing, dict):
        raise TaskError(f'{source}: "timing" must map {"/".join(TIMING_KEYS)} to seconds')
    extra = {k: v for k, v in data.items()
             if k not in ('name', 'parts', 'primary_actions', 'secondary_actions', 'needs',
                          'timing')}
    try:
        return Task(name=data['name'], parts=tuple(data['parts']),
                    primary_actions=tuple(data['primary_actions']),
                    secondary_actions={str(k): str(v) for k, v in secondary.items()},
                    needs={str(k): tuple(sorted(map(str, v))) for k, v in needs.items()},
                    timing={str(k): v for k, v in timing.items()}, extra=extra)
    except TaskError as error:
        raise TaskError(f'{source}: {error}') from None
