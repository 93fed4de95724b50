"""Demonstrations: the tokens one person performed, in order (paper Sec. III, Problem Formulation).

Every token must be declared by the task; errors name where the demonstration came from.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from assembly_assist.method.task import NOOP, TaskError


class DemoError(ValueError):
    """A demonstration file is malformed or uses undeclared tokens."""


@dataclass(frozen=True)
class Demonstration:
    """The tokens one person performed, in order, with where they came from."""

    user: str
    tokens: tuple
    meta: dict = field(default_factory=dict, hash=False, compare=False)
    source: str = ''


def check_demonstration(demo, task):
    """Raise DemoError unless every token is declared and the demonstration has a primary action.

    Secondary actions after the last primary action belong to no step (paper Sec. III: a step
    set precedes a primary action) and are an error too.
    """
    where = demo.source or demo.user
    if not demo.tokens:
        raise DemoError(f'{where}: empty demonstration (user {demo.user})')
    for token in demo.tokens:
        if token == NOOP:
            continue
        try:
            task.check_token(token)
        except TaskError:
            raise DemoError(f'{where}: undeclared token {token!r} (task {task.name})') from None
    primaries = [t for t in demo.tokens if task.is_primary(t)]
    if not primaries:
        raise DemoError(f'{where}: no primary action (user {demo.user})')
    if len(set(primaries)) != len(primaries):
        repeated = next(t for t in primaries if primaries.count(t) > 1)
        raise DemoError(f'{where}: primary action {repeated!r} performed twice')
    if not task.is_primary(demo.tokens[-1]) and demo.tokens[-1] != NOOP:
        raise DemoError(f'{where}: ends with secondary action {demo.tokens[-1]!r} after the '
                        'last primary action')
    return demo


