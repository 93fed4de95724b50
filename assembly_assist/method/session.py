"""The online session of a person (paper Sec. III, Online Execution Phase; INTERFACES.md).

The one home of the step and acceptance rules ("Step semantics" in INTERFACES.md), used by
infer_node for live input, by ``assembly_assist predict`` and by the bag reader, which rebuilds a
recorded demonstration by replaying the recorded messages through ``History``:

- the step set s_{t+1} is the secondary actions reported between primary actions t and t+1;
  ``NOOP`` reports an empty step explicitly;
- when none was reported and ``assume_prediction_accepted`` is true, the step set that was
  published as the prediction counts as performed (an abstention counts as NOOP);
- an input is rejected, and changes nothing, when it is not a bare token (``malformed``:
  empty, longer than ``MAX_CHARS``, with a control character such as NUL, non-ASCII or inner
  whitespace, or more than ``interfaces.MAX_PADDING`` ASCII whitespace characters around it,
  see ``interfaces.bare_token``), not a token of the task (``undeclared``), a primary action
  given as a secondary one or the reverse (``wrong_topic``), or a primary action already
  performed by this person (``repeated``); a few ASCII whitespace characters around a token
  are ignored;
- when the last primary action is performed the task is complete and, in an ``OnlineSession``,
  the next person starts at once; a repeat of that last action (``ros2 topic pub`` at 1 Hz) is
  still ``repeated`` until ``reset``.
"""
from __future__ import annotations

import random
from collections import Counter
from dataclasses import dataclass

from assembly_assist.interfaces import NOOP, TextError, bare_token
from assembly_assist.method.predictors import Predictor, format_steps, make_predictor
from assembly_assist.method.steps import StepSequence, step_key
from assembly_assist.method.task import Task, TaskError

MAX_CHARS = 256
REASONS = ('malformed', 'undeclared', 'wrong_topic', 'repeated')
PRIMARY, SECONDARY = 'primary', 'secondary'


class SessionError(ValueError):
    """An input the session does not accept; it leaves the session unchanged.

    ``reason`` is one of ``REASONS``.
    """

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class Accepted:
    """An accepted input: its token, its kind (PRIMARY or SECONDARY), whether it ended the task."""

    token: str
    kind: str
    completed: bool = False


def read_token(text: str) -> str:
    """The bare token of an input text (``interfaces.bare_token``), else SessionError."""
    if len(text) > MAX_CHARS:
        raise SessionError('malformed', f'input of {len(text)} characters (at most {MAX_CHARS})')
    try:
        token = bare_token(text)
    except TextError as error:
        raise SessionError('malformed', str(error)) from None
    if not token:
        raise SessionError('malformed', 'empty input')
    return token


class History:
    """The history x = (s_1, a_1, ..., s_t, a_t) of one person, built input by input.

    Parameters
    ----------
    task : Task
        The declared vocabulary.
    abstraction : str
        How step sets are compared (``'part'`` or ``'action'``, see ``steps.step_key``).
    assume_prediction_accepted : bool
        With no secondary action reported before a primary action, the published prediction
        counts as performed.
    after : str, optional
        The last primary action of the previous person: until this person performs one, a
        repeat of it (``ros2 topic pub`` at 1 Hz) is ``repeated``.
    """

    def __init__(self, task: Task, abstraction: str = 'part',
                 assume_prediction_accepted: bool = True, after: str | None = None):
        self.task = task
        self.abstraction = abstraction
        self.assume_prediction_accepted = assume_prediction_accepted
        self.after = after
        self.tokens: tuple[str, ...] = ()
        self.primaries: tuple[str, ...] = ()
        self.steps: tuple[tuple[str, ...], ...] = ()
        self.part_steps: tuple[tuple[str, ...], ...] = ()
        self.published: tuple[str, ...] | None = None
        self._pending: list[str] = []

    @property
    def time_step(self) -> int:
        """Number of primary actions performed so far (t)."""
        return len(self.primaries)

    @property
    def complete(self) -> bool:
        """True once every primary action of the task has been performed."""
        return self.time_step >= len(self.task.primary_actions)

    @property
    def last_primary(self) -> str | None:
        """The last primary action performed: this person's, else the previous person's."""
        return self.primaries[-1] if self.primaries else self.after

    @property
    def sequence(self) -> StepSequence:
        """The history as the predictors take it."""
        return StepSequence(self.primaries, self.steps, self.part_steps)

    def publish(self, step: tuple[str, ...] | None) -> None:
        """Record the step set now published as the prediction (None: abstained, nothing)."""
        if step is not None:
            undeclared = [part for part in step if part not in self.task.parts]
            if undeclared:
                raise SessionError('undeclared', f'prediction names parts not declared by task '
                                                 f'{self.task.name}: {undeclared}')
        self.published = step

    def kind_of(self, token: str) -> str:
        """PRIMARY or SECONDARY for a declared token (``NOOP`` is secondary), else SessionError."""
        if self.task.is_primary(token):
            return PRIMARY
        if token == NOOP or self.task.is_secondary(token):
            return SECONDARY
        raise SessionError('undeclared', f'undeclared token {token!r} (task {self.task.name})')

    def add(self, token: str, kind: str | None = None) -> Accepted:
        """Add one action; ``kind`` (PRIMARY or SECONDARY) is the topic it came on, if any.

        Raises SessionError (and changes nothing) when the action is not accepted.
        """
        found = self.kind_of(token)
        if kind is not None and kind != found:
            raise SessionError('wrong_topic', f'{token!r} is not a {kind} action of task '
                                              f'{self.task.name}')
        if self.complete:
            raise SessionError('repeated' if found == PRIMARY else 'wrong_topic',
                               f'{token!r} after the task is complete')
        if found == SECONDARY:
            self._pending.append(token)
            return Accepted(token, SECONDARY)
        if token in self.primaries:
            raise SessionError('repeated',
                               f'primary action {token!r} was already performed in this session')
        if token == self.after and not self.primaries:
            raise SessionError('repeated', f'primary action {token!r} was just performed '
                                           "(the last one of the previous person's task)")
        performed = self._performed()
        fetched = [t for t in performed if t != NOOP]
        try:
            step = step_key(fetched, self.task, self.abstraction)
            part_step = step_key(fetched, self.task, 'part')
        except TaskError as error:
            raise SessionError('undeclared', str(error)) from None
        self.tokens += (*performed, token)
        self.primaries += (token,)
        self.steps += (step,)
        self.part_steps += (part_step,)
        self._pending = []
        return Accepted(token, PRIMARY, self.complete)

    def _performed(self) -> list[str]:
        """The secondary actions of the step set that the coming primary action closes."""
        if self._pending:
            return list(self._pending)
        if self.assume_prediction_accepted and self.published:
            return list(self.published)
        return []


class OnlineSession:
    """Actions in, predictions out, person after person: the functional core of infer_node.

    Parameters
    ----------
    model : Model
        The trained two-stage model.
    method : str
        One of ``predictors.METHODS``.
    seed : int
        Seed of the random tie-breaks: the same inputs and seed give the same predictions.
    assume_prediction_accepted : bool
        See ``History``.
    confidence_threshold : float
        The session abstains (publishes nothing) below this confidence.
    restart : bool
        Start the next person at once when the task is complete (infer_node); otherwise the
        session stays complete, predicting nothing (``assembly_assist predict``).
    predictor : Predictor, optional
        The predictor of ``method`` for ``model`` to use (it holds no state of a person, so
        sessions may share one and its caches); made when omitted.
    horizon : int
        How many steps ahead ``steps`` predicts (``Predictor.predict_steps``; 1: the next step
        only). The rollout draws from a copy of the random stream, so ``prediction`` (the first
        of ``steps``) is the same whatever the horizon.

    Raises
    ------
    ValueError
        If ``predictor`` is of another model or method, or ``horizon`` is not a positive int.
    """

    def __init__(self, model, method: str = 'two-stage', seed: int = 0,
                 assume_prediction_accepted: bool = True, confidence_threshold: float = 0.0,
                 restart: bool = True, predictor: Predictor | None = None, horizon: int = 1):
        if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
            raise ValueError(f'horizon must be a positive int, not {horizon!r}')
        if predictor is None:
            predictor = make_predictor(model, method)
        elif predictor.model is not model or predictor.method != method:
            raise ValueError(f'the predictor is of another model or method than {method!r}')
        self.model = model
        self.task = model.task
        self.predictor = predictor
        self.rng = random.Random(seed)
        self.assume_prediction_accepted = assume_prediction_accepted
        self.confidence_threshold = confidence_threshold
        self.restart = restart
        self.horizon = horizon
        self.rejected = Counter(dict.fromkeys(REASONS, 0))
        self.number = 0
        self._start_person()

    @property
    def text(self) -> str:
        """The current prediction in the topic's format ('' when abstaining)."""
        return self.prediction.text(self.confidence_threshold)

    @property
    def steps_text(self) -> str:
        """The next ``horizon`` steps as ``/assembly/predicted_steps`` carries them."""
        return format_steps(self.steps, self.confidence_threshold)

    @property
    def time_step(self) -> int:
        """Number of primary actions the current person has performed."""
        return self.history.time_step

    @property
    def complete(self) -> bool:
        """True when the current person has performed every primary action."""
        return self.history.complete

    def set_assume_prediction_accepted(self, value: bool) -> None:
        """Change the step semantics from the next primary action on."""
        self.assume_prediction_accepted = value
        self.history.assume_prediction_accepted = value

    def set_confidence_threshold(self, value: float) -> None:
        """Change the abstention threshold (the current prediction is published anew)."""
        self.confidence_threshold = value
        self._publish()

    def add(self, text: str, kind: str | None = None) -> Accepted:
        """Take one input text (``kind``: the topic it came on); what was accepted.

        A primary action is followed by the next prediction (``prediction``). Raises
        SessionError, counted in ``rejected``, for an input the rules refuse.
        """
        try:
            accepted = self.history.add(read_token(text), kind)
        except SessionError as error:
            self.rejected[error.reason] += 1
            raise
        if accepted.kind == PRIMARY:
            if accepted.completed and self.restart:
                self._start_person(after=accepted.token)
            else:
                self._predict()
        return accepted

    def reset(self) -> None:
        """End the current person's session and start the next one (the random stream goes on)."""
        self._start_person()

    def _start_person(self, after: str | None = None) -> None:
        self.number += 1
        self.history = History(self.task, self.model.options['abstraction'],
                               self.assume_prediction_accepted, after)
        self._predict()

    def _predict(self) -> None:
        sequence = self.history.sequence
        rollout = random.Random()
        rollout.setstate(self.rng.getstate())
        self.prediction = self.predictor.predict(sequence, self.rng)
        self.steps = ([self.prediction] if self.horizon == 1 else
                      self.predictor.predict_steps(sequence, self.horizon, rollout))
        self._publish()

    def _publish(self) -> None:
        self.history.publish(self.prediction.step if self.text else None)
