"""ament_pep257 over this package's code, as `colcon test` runs it (ros2/examples' test)."""

import pathlib

from ament_pep257.main import main
import pytest

#: This package's source folder (the test runs from any working directory).
PACKAGE = pathlib.Path(__file__).resolve().parent.parent


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    """Find no docstring problem."""
    rc = main(argv=[str(PACKAGE)])
    assert rc == 0, 'Found code style errors / warnings'
