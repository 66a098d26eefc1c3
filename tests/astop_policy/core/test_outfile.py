"""Output files: created new, never through a symlink, appended only by their own session."""

import json
import os

from astop_policy.core.errors import AstopError
from astop_policy.core.outfile import open_results, write_new
import pytest


def test_an_existing_file_is_never_overwritten(tmp_path):
    path = tmp_path / 'schedule.yaml'
    path.write_text('kept\n')
    with pytest.raises(AstopError, match='it exists, and an output file is never overwritten'):
        write_new(path, 'new\n')
    assert path.read_text() == 'kept\n'


def test_a_planted_symlink_is_not_followed(tmp_path):
    target = tmp_path / 'elsewhere'
    target.write_text('kept\n')
    os.symlink(target, tmp_path / 'results.jsonl')
    with pytest.raises(AstopError, match='it is a symlink, which is never followed'):
        open_results(tmp_path / 'results.jsonl', 'abc')
    assert target.read_text() == 'kept\n'


def test_results_of_another_session_are_not_appended_to(tmp_path):
    path = tmp_path / 'results.jsonl'
    path.write_text(json.dumps({'trial_id': 0, 'session_id': 'other'}) + '\n')
    with pytest.raises(AstopError, match='holds rows that are not results of this session'):
        open_results(path, 'abc')


def test_results_of_the_same_session_are_appended_to(tmp_path):
    path = tmp_path / 'results.jsonl'
    first = json.dumps({'trial_id': 0, 'session_id': 'abc'}) + '\n'
    path.write_text(first)
    with open_results(path, 'abc') as f:
        f.write(json.dumps({'trial_id': 1, 'session_id': 'abc'}) + '\n')
    assert path.read_text().splitlines()[0] == first.strip()
    assert len(path.read_text().splitlines()) == 2
