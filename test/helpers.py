"""Constants and small helpers shared by the tests (fixtures are in conftest.py)."""
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TASK = ROOT / 'config/tasks/shelf_game.yaml'
DEMOS = ROOT / 'data/shelf_game/shelf_game_demonstrations.csv'
HELD_OUT = '13433'


def offline_texts(model, tokens, seed=0, resets_at_completion=True):
    """The prediction texts an OnlineSession gives: first, then after each primary action."""
    from assembly_assist.method.session import OnlineSession
    session = OnlineSession(model, seed=seed)
    texts = [session.prediction.text()]
    for token in tokens:
        if model.task.is_primary(token):
            session.add_primary(token)
            if session.complete and resets_at_completion:
                session.reset()
            texts.append(session.prediction.text())
        else:
            session.add_secondary(token)
    return texts
