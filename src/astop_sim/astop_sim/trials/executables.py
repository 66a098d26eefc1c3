"""
Package executables resolved through the ament index, as ``ros2 run`` resolves them.

ros2pkg's rules exactly: the package's prefix comes from the ament index
(``ament_index_python.get_package_prefix`` over AMENT_PREFIX_PATH); its executables are the
files below ``<prefix>/lib/<package>/`` (walked recursively, sorted, directories starting with
'.' skipped) that the user may execute. Error texts are ros2run's. Used by the process
supervision of the trials and by the ``ros2 run`` of the shim (astop_ros2_shim).
"""

import os
from typing import Optional


class PackageNotFound(Exception):
    """The ament index has no package of this name (or AMENT_PREFIX_PATH is unset)."""

    def __init__(self, package_name: str, reason: str = '') -> None:
        """
        Create the error.

        :param package_name: the package looked up
        :param reason: why the index could not be searched, empty for a plain miss
        """
        message = f"Package '{package_name}' not found"
        super().__init__(f'{message} ({reason})' if reason else message)
        self.package_name = package_name
        self.reason = reason


class MultipleExecutables(Exception):
    """More than one executable of the package has the requested name."""

    def __init__(self, paths: list[str]) -> None:
        """
        Create the error.

        :param paths: the matching executables
        """
        super().__init__('\n- '.join(['Multiple executables found:'] + paths))
        self.paths = paths


def get_prefix_path(package_name: str) -> Optional[str]:
    """
    Return the install prefix of a package from the ament index, or None if not found.

    :param package_name: name of the ROS package
    :returns: the prefix, or None for an unknown or invalid package name
    :raises PackageNotFound: when AMENT_PREFIX_PATH is unset or empty
    """
    from ament_index_python.packages import get_package_prefix, PackageNotFoundError
    try:
        return get_package_prefix(package_name)
    except (PackageNotFoundError, ValueError):
        return None
    except OSError as error:  # ament_index_python raises EnvironmentError without the path
        raise PackageNotFound(
            package_name, f'{error}; source the workspace (install/setup.bash) first')


def get_executable_paths(*, package_name: str) -> list[str]:
    """
    Return the executable files below ``<prefix>/lib/<package_name>``, sorted.

    :param package_name: name of the ROS package
    :returns: paths of the files the user may execute (os.access X_OK)
    :raises PackageNotFound: when the package is not in the ament index
    """
    prefix_path = get_prefix_path(package_name)
    if prefix_path is None:
        raise PackageNotFound(package_name)
    base_path = os.path.join(prefix_path, 'lib', package_name)
    executable_paths = []
    for dirpath, dirnames, filenames in os.walk(base_path):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith('.'))
        for filename in sorted(filenames):
            path = os.path.join(dirpath, filename)
            if os.access(path, os.X_OK):
                executable_paths.append(path)
    return executable_paths


def get_executable_path(*, package_name: str, executable_name: str) -> Optional[str]:
    """
    Return the package's executable of this name, or None if there is none.

    :param package_name: name of the ROS package
    :param executable_name: file name of the executable
    :returns: its path, or None
    :raises PackageNotFound: when the package is not in the ament index
    :raises MultipleExecutables: when several executables have this name
    """
    matches = [
        path for path in get_executable_paths(package_name=package_name)
        if os.path.basename(path) == executable_name]
    if len(matches) > 1:
        raise MultipleExecutables(matches)
    return matches[0] if matches else None
