"""Entry point of ``python -m astop_ros2_shim`` (what tools/ros2 executes)."""

import sys

from astop_ros2_shim.cli import main

if __name__ == '__main__':
    sys.exit(main())
