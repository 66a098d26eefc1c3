"""The astop command line: train, crossplay, policies, and its error handling."""

import filecmp
import json
import subprocess
import sys

from astop_policy.cli import field_docs, main, write_policies
from astop_policy.core.learners import TrainConfig


def test_train_writes_a_policy_file(tmp_path, capsys):
    out = tmp_path / 'p.json'
    assert main(['train', 'fig3', '--algorithm', 'SP', '--seed', '3', '-o', str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc['algorithm'] == 'SP' and doc['seed'] == 3
    assert 'training reward 1.000 (normalised' in capsys.readouterr().out


def test_crossplay_reports_groups(tmp_path, capsys):
    for algorithm in ('SP', 'ASTOP'):
        for seed in range(3):
            main(['train', 'fig3', '--algorithm', algorithm, '--seed', str(seed),
                  '-o', str(tmp_path / f'{algorithm}{seed}.json')])
    capsys.readouterr()
    assert main(['crossplay', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert 'normalised' in out and 'ASTOP' in out and '(SP, ASTOP)' in out
    assert 'label-free optimum 0.800' in out


def test_bad_graph_is_one_line_and_exit_two(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('nodes: []\nedges: []\nagents: []\n')
    assert main(['train', str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('astop: error: ') and 'bad.yaml' in err and 'Traceback' not in err


def test_bad_option_value_is_reported(capsys):
    assert main(['train', 'fig3', '--confidence', '-1']) == 2
    assert 'confidence must be > 0 standard errors' in capsys.readouterr().err


def test_bad_scoring_rule_is_reported(capsys):
    assert main(['train', 'fig3', '--scoring', 'soft']) == 2
    assert "unknown scoring rule 'soft'" in capsys.readouterr().err


def test_verify_checks_policies_of_a_game_file(capsys):
    assert main(['verify', 'fig3', '--seeds', '4']) == 0
    out = capsys.readouterr().out
    assert 'fig3: label-free optimum 0.800; OP-optimal orbit tuples: 1' in out
    for algorithm in ('SP', 'OP', 'ASTOP', 'VSOP'):
        assert f'{algorithm:<6} converged 4/4' in out


def test_verify_on_random_graphs_reports_agreement_per_cell(capsys):
    assert main(['verify', '--cells', '2x5', '--graphs', '3', '--workers', '1']) == 0
    out = capsys.readouterr().out
    assert '100.00% of 12' in out and 'lowest agreement 100.00%' in out


def test_console_error_has_no_traceback(tmp_path):
    bad = tmp_path / 'corrupt.json'
    bad.write_text('{')
    proc = subprocess.run([sys.executable, '-m', 'astop_policy.cli', 'crossplay', str(bad)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'corrupt.json: not valid JSON' in proc.stderr and 'Traceback' not in proc.stderr


def test_options_come_with_their_docstrings():
    docs = field_docs(TrainConfig)
    assert docs['seed'].startswith('Seed of the run')


def test_shipped_policies_regenerate_byte_identical(tmp_path, repo_root):
    written = write_policies(tmp_path)
    assert len(written) == 180
    for path in written:
        shipped = repo_root / 'policies' / path.relative_to(tmp_path)
        assert shipped.exists(), f'{shipped} missing: run astop policies'
        assert filecmp.cmp(path, shipped, shallow=False), f'{shipped} differs'
