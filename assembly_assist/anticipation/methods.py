"""The methods of `assembly_assist simulate` and its default horizon (cheap to import: the CLI).

Those of ``interfaces.METHODS`` (the trained predictors), plus ``none`` (no robot), ``reactive``
(the arm fetches only what is asked for) and ``oracle`` (the person's true future); the rules of
each are in ``simulation``.
"""
from __future__ import annotations

from assembly_assist.interfaces import METHODS

NO_ROBOT = 'none'
REACTIVE = 'reactive'
ORACLE = 'oracle'
SIMULATION_METHODS = (NO_ROBOT, REACTIVE, *METHODS, ORACLE)
DEFAULT_HORIZON = 3
