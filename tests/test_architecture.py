"""
The import direction of the packages: cores never import nodes, packages never import upward.

Every ``import`` of the project's Python code (module level and inside functions alike) is an
edge of a module graph, read with :mod:`ast` from the source. The rules:

- the packages stack as astop_policy <- astop_sim <- astop_ros2_shim: a package imports only
  from itself and the ones before it;
- the ROS-free cores (the learning core, the physics core, the referee's scoring core, the
  world's fleet, arena and colours, the live view's scene, the bag type store, the machine
  description of the benchmarks) import no ROS client library and no module that is
  not a core: the nodes depend on them, never the reverse;
- no module imports itself through others (no import cycles).
"""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
#: The ament_python packages, in dependency order.
PACKAGES = ('astop_policy', 'astop_sim', 'astop_ros2_shim')
#: The ROS-free cores: package prefixes (every module below) and single modules.
CORE_PACKAGES = ('astop_policy.core', 'astop_sim.physics')
CORE_MODULES = ('astop_sim.referee.core', 'astop_sim.world.fleet', 'astop_sim.world.arena',
                'astop_sim.world.colours', 'astop_sim.viz.scene', 'astop_sim.viz.convert',
                'astop_sim.viz.channels', 'astop_sim.viz.jsonmsg', 'astop_sim.bag.typestore',
                'astop_sim.bag.errors', 'astop_sim.bench.machine')
#: Top-level modules of the ROS client library and its generated interfaces.
ROS = ('rclpy', 'rosidl_runtime_py', 'rosidl_parser', 'rcl_interfaces', 'builtin_interfaces',
       'std_msgs', 'geometry_msgs', 'tf2_msgs', 'visualization_msgs', 'rosgraph_msgs',
       'crazyflie_interfaces', 'motion_capture_tracking_interfaces', 'astop_interfaces')


def _modules() -> dict[str, pathlib.Path]:
    out = {}
    for package in PACKAGES:
        base = ROOT / 'src' / package
        for path in sorted((base / package).rglob('*.py')):
            parts = list(path.relative_to(base).with_suffix('').parts)
            if parts[-1] == '__init__':
                parts = parts[:-1]
            out['.'.join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str) -> set[str]:
    """Return the modules ``name`` imports: project modules resolved, others top-level."""
    tree = ast.parse(MODULES[name].read_text(), str(MODULES[name]))
    package = name if MODULES[name].name == '__init__.py' else name.rpartition('.')[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                base = '.'.join(package.split('.')[:len(package.split('.')) - node.level + 1]
                                + ([base] if base else []))
            for alias in node.names:
                sub = f'{base}.{alias.name}'
                found.add(sub if sub in MODULES else base)
    return {m if m in MODULES else m.split('.')[0] for m in found if m}


GRAPH = {name: _imports(name) - {name} for name in MODULES}


def _is_core(name: str) -> bool:
    return name in CORE_MODULES or any(name == p or name.startswith(p + '.')
                                       for p in CORE_PACKAGES)


def test_the_listed_cores_exist():
    missing = [m for m in CORE_MODULES + CORE_PACKAGES if m not in MODULES]
    assert not missing, f'cores listed here but not in the source tree: {missing}'


@pytest.mark.parametrize('package', PACKAGES)
def test_a_package_imports_only_itself_and_the_packages_before_it(package):
    later = PACKAGES[PACKAGES.index(package) + 1:]
    wrong = sorted((m, i) for m, imports in GRAPH.items() if m.split('.')[0] == package
                   for i in imports if i.split('.')[0] in later)
    assert not wrong, f'{package} imports from packages that depend on it: {wrong}'


def test_cores_import_no_ros_and_no_node():
    wrong = sorted((m, i) for m, imports in GRAPH.items() if _is_core(m) for i in imports
                   if i.split('.')[0] in ROS or (i in MODULES and not _is_core(i)))
    assert not wrong, f'ROS-free cores importing ROS or non-core modules: {wrong}'


def test_no_import_cycles():
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(GRAPH[v] & MODULES.keys()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(MODULES):
        if v not in index:
            visit(v)
    assert not cycles, f'import cycles: {cycles}'
