"""ament_flake8 over this package's code, as `colcon test` runs it (ros2/examples' test)."""

import pathlib

from ament_flake8.main import main_with_errors
import pytest

#: This package's source folder (the test runs from any working directory).
PACKAGE = pathlib.Path(__file__).resolve().parent.parent


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    """Find no flake8 problem (ament's configuration: 99 columns, single quotes)."""
    rc, errors = main_with_errors(argv=[str(PACKAGE)])
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)
