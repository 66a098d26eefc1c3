"""Shared pytest configuration: the repository root, ROS domain ids."""

import pathlib

import domain_coordinator
import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent


@pytest.fixture
def repo_root() -> pathlib.Path:
    """Return the repository checkout."""
    return ROOT


@pytest.fixture
def domain_id():
    """
    Yield a ROS_DOMAIN_ID (1..100) that no other process holding one uses meanwhile.

    domain_coordinator reserves it with a local port, so concurrent test runs (and
    developers' sessions that use it) never share a domain.
    """
    with domain_coordinator.domain_id() as domain:
        yield domain
