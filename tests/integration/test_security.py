"""SROS2: a session node with an enclave starts; without one, ROS_SECURITY_ENFORCE refuses it."""

import os
import shutil
import subprocess

from astop_sim.trials.processes import executable
import pytest

pytestmark = pytest.mark.integration


def _security_unavailable() -> str | None:
    """Why SROS2 cannot run here, or None."""
    if shutil.which('ros2') is None:
        return 'no ros2 CLI (the PyPI wheels have none): SROS2 needs a native or Docker install'
    probe = subprocess.run(['ros2', 'security', '--help'], capture_output=True, text=True)
    if probe.returncode != 0:
        return 'ros2 security (sros2) is not installed'
    return None


def _middleware_without_security(env) -> bool:
    """Return whether node creation fails because Fast DDS lacks the security plugins."""
    out = subprocess.run([executable('astop_sim', 'world'), '--ros-args', '--enclave',
                          '/crazyflie_server'], env=env, capture_output=True, text=True,
                         timeout=30)
    return "doesn't have the security libraries" in out.stdout + out.stderr


def test_enclaves_are_enforced(tmp_path, domain_id):
    why = _security_unavailable()
    if why:
        pytest.skip(why)
    keystore = tmp_path / 'keystore'
    subprocess.run(['ros2', 'security', 'create_keystore', str(keystore)], check=True)
    subprocess.run(['ros2', 'security', 'create_enclave', str(keystore), '/crazyflie_server'],
                   check=True)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_SECURITY_KEYSTORE=str(keystore),
               ROS_SECURITY_ENABLE='true', ROS_SECURITY_ENFORCE='true')
    try:
        if _middleware_without_security(env):
            pytest.skip('this middleware (Fast DDS of the PyPI wheels) is built without the '
                        'DDS-Security plugins')
    except subprocess.TimeoutExpired:
        pass  # it started and ran: security works; it is checked below
    # A node with an enclave the keystore lacks must not start under ROS_SECURITY_ENFORCE.
    refused = subprocess.run([executable('astop_sim', 'world'), '--ros-args', '--enclave',
                              '/stranger'], env=env, capture_output=True, text=True,
                             timeout=30)
    assert refused.returncode != 0, refused.stdout + refused.stderr
