"""
Fixtures of the integration tests: real processes on an isolated ROS_DOMAIN_ID.

Every test gets its own domain id and a :class:`ProcessGroup` whose processes are stopped
when the test ends, pass or fail. Waits are bounded and say what they waited for.
"""

import json
import os
import pathlib
import sys

from astop_sim.trials.processes import executable, ProcessGroup, ros_args, wait_for
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
POLICIES = ROOT / 'policies'
# Test helpers beside this file (cfpy: the crazyflie_py-shaped client) import as top-level
# modules (pytest's importlib mode has no test packages).
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))


class Session:
    """The processes of one test on its own ROS_DOMAIN_ID, and helpers to start them."""

    def __init__(self, group: ProcessGroup, tmp_path: pathlib.Path, domain_id: int) -> None:
        self.group = group
        self.tmp_path = tmp_path
        self.domain_id = domain_id

    @staticmethod
    def policy(graph: str, algorithm: str, seed: int) -> pathlib.Path:
        """Path of a shipped policy file."""
        return POLICIES / graph / f'{graph}-{algorithm.lower()}-s{seed:02d}.json'

    def world(self, graph: str = 'fig3', rtf: float = 10.0, **params) -> None:
        """Start the world node."""
        self.group.start('world', [executable('astop_sim', 'world')] + ros_args(
            dict(graph=graph, real_time_factor=float(rtf), **params)))

    def drone(self, name: str, seat: int, files, **params) -> None:
        """Start a drone node flying ``files`` (policy paths) in ``seat``."""
        self.group.start(name, [executable('astop_policy', 'drone')] + ros_args(
            dict(use_sim_time=True, drone=name, seat=seat,
                 policy_files=[str(f) for f in files], **params), {'__node': name}))

    def referee(self, results: pathlib.Path, **params) -> None:
        """Start the referee writing results to ``results``."""
        self.group.start('referee', [executable('astop_sim', 'referee')] + ros_args(
            dict(use_sim_time=True, results_file=str(results), **params)))

    @staticmethod
    def read_results(path: pathlib.Path) -> list[dict]:
        """Rows of a referee results file (empty when it does not exist yet)."""
        if not path.exists():
            return []
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]

    def recorded(self, name: str) -> tuple[int, int]:
        """Return (written, received) from recorder ``name``'s 'recorded N of M messages'."""
        log = self.group.log(name)
        assert 'recorded ' in log, f'{name} did not report its counts:\n{log[-2000:]}'
        words = log.rsplit('recorded ', 1)[1].split()
        assert words[1] == 'of' and words[3] == 'messages', log[-500:]
        return int(words[0]), int(words[2])

    def logs(self) -> str:
        """Return the tail of every process log, for failure messages."""
        return '\n'.join(f'--- {name}\n{self.group.log(name)[-1500:]}'
                         for name in self.group.procs)

    def wait_results(self, path: pathlib.Path, count: int, timeout: float) -> list[dict]:
        """Wait until ``count`` rows are in ``path``; fail with the logs otherwise."""
        try:
            wait_for(lambda: len(self.read_results(path)) >= count, timeout,
                     f'{count} trial result(s) in {path}')
        except Exception as exc:  # noqa: BLE001 - re-raised with the logs
            raise AssertionError(f'{exc}\n{self.logs()}') from None
        return self.read_results(path)


@pytest.fixture
def session(tmp_path, domain_id):
    """Yield the processes of the test on its own domain; every one is stopped at the end."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    group = ProcessGroup(tmp_path / 'logs', env)
    try:
        yield Session(group, tmp_path, domain_id)
    finally:
        group.stop_all(grace=3.0)
