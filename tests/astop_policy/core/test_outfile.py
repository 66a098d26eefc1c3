"""Output files: created new, never through a symlink, appended only by their own session."""

import json
import os
import pathlib

from astop_policy.core.errors import AstopError
from astop_policy.core.outfile import new_output_dir, open_results, write_new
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


def test_without_out_every_run_gets_a_new_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    first, second = new_output_dir('', 'out/x'), new_output_dir('', 'out/x')
    assert first != second and first.parent == second.parent == pathlib.Path('out/x')
    assert first.is_dir() and second.is_dir()


def test_a_new_or_empty_out_is_taken(tmp_path):
    (tmp_path / 'empty').mkdir()
    assert new_output_dir(str(tmp_path / 'empty'), 'out/x') == tmp_path / 'empty'
    assert new_output_dir(str(tmp_path / 'new' / 'run'), 'out/x').is_dir()


def test_an_out_that_holds_a_file_is_refused_and_left_alone(tmp_path):
    (tmp_path / 'table1.md').write_text('kept')
    with pytest.raises(AstopError, match='exists and is not an empty folder; a run never '
                       r'writes into an existing output folder \(give a new --out, or none for '
                       r'a new out/x/<date>-<time>\)'):
        new_output_dir(str(tmp_path), 'out/x')
    assert (tmp_path / 'table1.md').read_text() == 'kept'


def test_a_symlink_to_an_empty_folder_is_refused(tmp_path):
    (tmp_path / 'empty').mkdir()
    (tmp_path / 'link').symlink_to(tmp_path / 'empty')
    with pytest.raises(AstopError, match='link: exists and is not an empty folder'):
        new_output_dir(str(tmp_path / 'link'), 'out/x')
