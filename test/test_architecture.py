"""The layers of docs/architecture.md: what each subpackage imports, no cycles, no rclpy."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / 'assembly_assist'

# layer -> the layers its modules may import (itself included). interfaces <- method <- io <-
# ros / cli, and planner <- ros / cli; the planner reads its files through io.resources only;
# anticipation (the fetch scheduler, the simulation) <- ros / cli / bench.
ALLOWED = {
    'interfaces': {'interfaces'},
    'method': {'interfaces', 'method'},
    'io': {'interfaces', 'method', 'io'},
    'planner': {'interfaces', 'io.resources', 'planner'},
    'anticipation': {'interfaces', 'method', 'io', 'planner', 'anticipation'},
    'ros': {'interfaces', 'method', 'io', 'planner', 'anticipation', 'ros'},
    'cli': {'interfaces', 'method', 'io', 'planner', 'anticipation', 'ros', 'cli'},
    'bench': {'interfaces', 'method', 'io', 'planner', 'anticipation', 'ros', 'bench'},
}
PURE = ('interfaces', 'method', 'io', 'planner', 'anticipation')


def modules():
    """Every module of the package by dotted name (without the package prefix)."""
    found = {}
    for path in sorted(PACKAGE.rglob('*.py')):
        parts = path.relative_to(PACKAGE).with_suffix('').parts
        if parts[-1] == '__init__':
            parts = parts[:-1]
        if parts:
            found['.'.join(parts)] = path
    return found


def imported(path):
    """The package modules a file imports, at module level or inside functions."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            assert node.level == 0, f'{path}: relative import (use absolute imports)'
            if node.module.startswith('assembly_assist.'):
                module = node.module.removeprefix('assembly_assist.')
                names.update(f'{module}.{alias.name}' for alias in node.names)
                names.add(module)
            elif node.module == 'assembly_assist':
                names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.Import):
            names.update(
                a.name.removeprefix('assembly_assist.')
                for a in node.names
                if a.name.startswith('assembly_assist.')
            )
    known = modules()
    return {name for name in names if name in known}


def layer(module):
    return module.split('.')[0]


def allows(importer, target):
    return any(
        target == allowed or target.startswith(allowed + '.')
        for allowed in ALLOWED[layer(importer)]
    )


def test_every_module_belongs_to_a_layer():
    assert {layer(m) for m in modules()} <= set(ALLOWED)


@pytest.mark.parametrize('module', sorted(modules()))
def test_imports_point_down_the_layers(module):
    wrong = sorted(t for t in imported(modules()[module]) if not allows(module, t))
    assert not wrong, f'{module} may not import {wrong}'


def test_no_import_cycle_between_modules():
    graph = {m: imported(p) - {m} for m, p in modules().items()}
    state = {}

    def visit(module, path):
        state[module] = 'open'
        for target in graph[module]:
            if state.get(target) == 'open':
                cycle = path[path.index(target) :] + [target]
                raise AssertionError(f'import cycle: {" -> ".join(cycle)}')
            if target not in state:
                visit(target, path + [target])
        state[module] = 'done'

    for module in graph:
        if module not in state:
            visit(module, [module])


def test_the_pure_layers_load_no_rclpy():
    pure = sorted(f'assembly_assist.{m}' for m in modules() if layer(m) in PURE)
    code = (
        'import importlib, sys\n'
        f'for name in {pure!r}:\n'
        '    importlib.import_module(name)\n'
        'print(sorted(m for m in sys.modules if m.split(".")[0] in '
        '("rclpy", "rcl_interfaces", "std_msgs")))'
    )
    result = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == '[]'
