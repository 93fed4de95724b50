"""The online session of one person (Sec. III, Online Execution Phase; INTERFACES.md)."""

from __future__ import annotations

import random

from assembly_assist.method.predictors import Predictor
from assembly_assist.method.steps import StepSequence, step_key
from assembly_assist.method.task import NOOP, TaskError


class SessionError(ValueError):
    """An action that the online session cannot accept (it leaves the session unchanged).

    ``reason`` says why: 'undeclared' (not a token of the task), 'wrong_kind' (a primary action
    given as secondary or the reverse), 'repeated' (a primary action already performed) or
    'complete' (the task is done).
    """

    def __init__(self, reason, message):
        super().__init__(message)
        self.reason = reason


class OnlineSession:
    """One person's session: actions in, predictions out (the infer_node's functional core).

    Step semantics (INTERFACES.md): the step set before a primary action is what was reported
    with ``add_secondary`` since the previous one; when nothing was reported and
    ``assume_prediction_accepted`` is true, the published prediction counts as performed (an
    abstention, below ``confidence_threshold``, counts as NOOP).
    """

    def __init__(
        self,
        model,
        method='two-stage',
        seed=0,
        assume_prediction_accepted=True,
        confidence_threshold=0.0,
    ):
        self.model = model
        self.task = model.task
        self.predictor = Predictor(model, method)
        self.rng = random.Random(seed)
        self.assume_prediction_accepted = assume_prediction_accepted
        self.confidence_threshold = confidence_threshold
        self.reset()

    def reset(self):
        """Start a new person (the random stream goes on)."""
        self.steps, self.part_steps, self.primaries = [], [], []
        self.history = ()
        self._pending, self._explicit_noop = [], False
        self.prediction = self._predict()

    @property
    def time_step(self):
        """Number of primary actions performed so far."""
        return len(self.primaries)

    @property
    def complete(self):
        """True once every primary action of the task has been performed."""
        return self.time_step >= len(self.task.primary_actions)

    def _predict(self):
        history = StepSequence(tuple(self.primaries), tuple(self.steps), tuple(self.part_steps))
        return self.predictor.predict(history, self.rng)

    def _misfit(self, token, wanted):
        if self.task.is_primary(token) or self.task.is_secondary(token):
            return SessionError(
                'wrong_kind', f'{token!r} is not a {wanted} action of task {self.task.name}'
            )
        return SessionError('undeclared', f'undeclared token {token!r} (task {self.task.name})')

    def add_secondary(self, token):
        """Record a secondary action (token, part type or NOOP) performed by or for the person."""
        if self.complete:
            raise SessionError(
                'complete', f'secondary action {token!r} after the task is complete'
            )
        if token == NOOP:
            self._explicit_noop = True
            return
        if not self.task.is_secondary(token):
            raise self._misfit(token, 'secondary')
        self._pending.append(token)

    def add_primary(self, token):
        """Record a primary action, close its step set and return the new prediction."""
        if not self.task.is_primary(token):
            raise self._misfit(token, 'primary')
        if token in self.primaries:
            raise SessionError(
                'repeated', f'primary action {token!r} was already performed in this session'
            )
        performed = list(self._pending)
        if not performed and not self._explicit_noop and self.assume_prediction_accepted:
            if self.prediction.text(self.confidence_threshold):
                performed = list(self.prediction.step)
        abstraction = self.model.options['abstraction']
        try:
            self.steps.append(step_key(performed, self.task, abstraction))
            self.part_steps.append(step_key(performed, self.task, 'part'))
        except TaskError as error:
            raise SessionError('undeclared', str(error)) from None
        self.primaries.append(token)
        self.history += tuple(performed) + (token,)
        self._pending, self._explicit_noop = [], False
        self.prediction = self._predict()
        return self.prediction


def predict_history(model, tokens, method='two-stage', seed=0):
    """The prediction after a history of tokens (for ``assembly_assist predict``)."""
    session = OnlineSession(model, method, seed, assume_prediction_accepted=False)
    for token in tokens:
        if model.task.is_primary(token):
            session.add_primary(token)
        else:
            session.add_secondary(token)
    return session.prediction
