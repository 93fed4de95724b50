"""Where the bundled files (config/, models/, data/) are: the source tree, else the install."""
from __future__ import annotations

import sys
from pathlib import Path

import yaml

PACKAGE = 'assembly_assist'
SOURCE_ROOT = Path(__file__).resolve().parents[2]

# The bundled files, relative to the checkout or to share/assembly_assist.
SHELF_GAME_TASK = 'config/tasks/shelf_game.yaml'
SHELF_GAME_DEMOS = 'data/shelf_game/shelf_game_demonstrations.csv'
SHELF_GAME_SESSION = 'data/sessions/shelf_game_13433'
SHELF_GAME_MODEL = 'models/shelf_game.json'
BOOKCASE_TASK = 'config/tasks/bookcase.yaml'
BOOKCASE_DEMOS = 'data/bookcase/bookcase_users.csv'
WORKCELL = 'config/workcell.yaml'
ARM_URDF = 'models/j2n6s300.urdf'


def bundled_path(relative):
    """Path of a bundled file such as 'config/tasks/bookcase.yaml'.

    The checkout's copy wins when it exists (tests and the README run from it); otherwise the
    package's share directory: through the ament index, else under this Python's prefix (where
    pip puts it, so that it is found without AMENT_PREFIX_PATH too).
    """
    candidates = [SOURCE_ROOT / relative]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory(PACKAGE)) / relative)
    except (ImportError, LookupError, ValueError, OSError):
        pass
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE / relative)
    return next((path for path in candidates if path.exists()), candidates[0])


def task_path(name):
    """Path of the bundled task file of the task called ``name`` (config/tasks/<name>.yaml)."""
    return bundled_path(f'config/tasks/{name}.yaml')


def read_yaml(path, error, kind):
    """The data of a YAML file; ``error`` (an exception type) says what is wrong and where.

    ``kind`` names the file in the message, e.g. 'cannot read workcell <path> (...)'.
    """
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except OSError as exc:
        raise error(f'cannot read {kind} {path} ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        raise error(f'{kind} {path} is not valid YAML ({exc})') from None
