"""The package and its tests pass ruff with the project's ruff.toml (as ros2/examples lints)."""
import shutil
import subprocess
import sys
from pathlib import Path

from helpers import ROOT


def test_ruff_finds_nothing():
    ruff = Path(sys.executable).with_name('ruff')
    ruff = str(ruff) if ruff.exists() else shutil.which('ruff')
    assert ruff, 'ruff is not installed (requirements-test.txt)'
    result = subprocess.run([ruff, 'check', '--no-cache', '--config', str(ROOT / 'ruff.toml'),
                             'assembly_assist', 'test', 'setup.py'],
                            capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
