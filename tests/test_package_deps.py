"""
Every import of a package's code is declared in its package.xml, under its rosdep key.

``rosdep install --from-paths src`` then installs what the code needs: ROS packages under
their own names, Python libraries under their rosdep keys (``python3-<name>`` where Debian and
Ubuntu package them, ``python3-<name>-pip`` where rosdep installs them with pip). The table
below is the mapping; an import missing from it fails, so a new dependency must be given its
key (and declared) before it lands.
"""

import ast
import pathlib
import sys
import xml.etree.ElementTree as ElementTree

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent

#: Top-level Python module -> rosdep key.
ROSDEP_KEYS = {
    # ROS 2 packages: the key is the package name.
    **{name: name for name in (
        'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'std_srvs',
        'geometry_msgs', 'rosgraph_msgs', 'visualization_msgs', 'tf2_msgs',
        'ament_index_python', 'rosidl_parser', 'launch', 'launch_ros', 'astop_interfaces',
        'astop_policy', 'crazyflie_interfaces', 'motion_capture_tracking_interfaces',
        'domain_coordinator', 'astop_sim')},
    # Python libraries packaged by Debian/Ubuntu.
    'numpy': 'python3-numpy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'tqdm': 'python3-tqdm',
    # Python libraries rosdep installs with pip (PyPI only, or too old in the distributions).
    'pybullet': 'python3-pybullet-pip',
    'rosbags': 'python3-rosbags-pip',
    'mcap': 'python3-mcap-pip',
    'foxglove': 'python3-foxglove-sdk-pip',
}
#: The ament_python packages and the folders holding their code.
PACKAGES = {'astop_policy': ('astop_policy',), 'astop_sim': ('astop_sim', 'launch'),
            'astop_ros2_shim': ('astop_ros2_shim',)}


def imports(package: str) -> dict[str, str]:
    """Return the third-party top-level modules a package's code imports, each with a file."""
    found: dict[str, str] = {}
    root = ROOT / 'src' / package
    for folder in PACKAGES[package]:
        for path in sorted((root / folder).rglob('*.py')):
            for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split('.')[0]
                    if top not in sys.stdlib_module_names and top not in (package, '__future__'):
                        found.setdefault(top, str(path.relative_to(ROOT)))
    return found


def declared(package: str) -> set[str]:
    """Return every dependency key of a package.xml (depend, exec_depend, build_depend ...)."""
    tree = ElementTree.parse(ROOT / 'src' / package / 'package.xml')
    return {e.text.strip() for e in tree.getroot() if e.tag.endswith('depend') and e.text}


@pytest.mark.parametrize('package', sorted(PACKAGES))
def test_every_import_is_declared_under_its_rosdep_key(package):
    deps = declared(package)
    for module, where in sorted(imports(package).items()):
        assert module in ROSDEP_KEYS, f'{where} imports {module}, which has no rosdep key here'
        assert ROSDEP_KEYS[module] in deps, (
            f'{where} imports {module}: src/{package}/package.xml must declare '
            f'{ROSDEP_KEYS[module]}')


def test_the_interface_packages_depend_on_what_their_types_use():
    for package in ('astop_interfaces', 'crazyflie_interfaces',
                    'motion_capture_tracking_interfaces', 'tf2_msgs'):
        deps = declared(package)
        used = set()
        for path in (ROOT / 'src' / package).glob('*/*.*'):
            if path.suffix in ('.msg', '.srv'):
                for line in path.read_text().splitlines():
                    field = line.split('#')[0].split()
                    if field and '/' in field[0]:
                        used.add(field[0].split('/')[0])
        assert used <= deps, f'{package} uses {sorted(used - deps)} undeclared'
