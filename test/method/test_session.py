"""The online session: the step and acceptance rules of INTERFACES.md (Step semantics)."""
import pytest
from test_predictors import predict_after

from assembly_assist.method.session import OnlineSession, SessionError

from helpers import TOY, X1, toy_model


def test_session_rejects_bad_input_and_stays_unchanged():
    session = OnlineSession(toy_model(), assume_prediction_accepted=False)
    session.add_secondary('fa')
    session.add_primary('p1')
    before = (session.history, session.time_step, session.prediction)
    for bad, call in [('p1', session.add_primary), ('zz', session.add_primary),
                      ('fa', session.add_primary), ('zz', session.add_secondary),
                      ('p2', session.add_secondary)]:
        with pytest.raises(SessionError):
            call(bad)
    assert (session.history, session.time_step, session.prediction) == before
    with pytest.raises(SessionError, match='undeclared token'):
        session.add_secondary('zz')


def test_assumed_prediction_counts_as_the_performed_step():
    session = OnlineSession(toy_model(), seed=0)
    first = session.prediction.step
    session.add_primary('p1')
    assert session.steps[0] == first and session.history[:len(first)] == first
    session.add_secondary('NOOP')
    session.add_primary('p2')
    assert session.steps[1] == ()


def test_completed_task_predicts_nothing():
    session = OnlineSession(toy_model(), assume_prediction_accepted=False)
    for token in X1.split():
        (session.add_primary if TOY.is_primary(token) else session.add_secondary)(token)
    assert session.complete and session.prediction.step is None
    assert session.prediction.text() == ''
    with pytest.raises(SessionError, match='complete'):
        session.add_secondary('fa')
    session.reset()
    assert session.time_step == 0 and session.prediction.step is not None


def test_abstention_below_the_confidence_threshold():
    prediction = predict_after(toy_model(), 'fa p1 p2 fb p3')
    assert 0 < prediction.confidence <= 1
    assert prediction.text(prediction.confidence + 1e-9) == ''
    assert prediction.text(prediction.confidence) == 'NOOP'
