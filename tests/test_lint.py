"""
Run ament's Python linters, ament_flake8 and ament_pep257, over tests/ and tools/.

Both run as the ament_lint tools would in a colcon test, with their default configuration
(google import order, 99 columns, single quotes, pep257 docstrings). The packages' own code is
linted by each package's test/ (test_flake8.py, test_pep257.py), which ``colcon test`` and this
suite both run. A failure prints every finding.
"""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
PATHS = ['tests', 'tools']


def _lint(module: str) -> tuple[int, str]:
    """
    Run ``python -m <module> tests tools`` from the repository root.

    :returns: the exit code and the findings (the output without the lists of checked files).
    """
    result = subprocess.run([sys.executable, '-m', module, *PATHS], cwd=ROOT,
                            capture_output=True, text=True, timeout=600)
    output = (result.stdout + result.stderr).split('\nChecked files:')[0]
    findings = [line for line in output.splitlines() if not line.startswith('checking ')]
    return result.returncode, '\n'.join(findings).strip()


def test_ament_flake8():
    rc, findings = _lint('ament_flake8.main')
    assert rc == 0, f'ament_flake8 found problems:\n{findings}'


def test_ament_pep257():
    rc, findings = _lint('ament_pep257.main')
    assert rc == 0, f'ament_pep257 found problems:\n{findings}'
