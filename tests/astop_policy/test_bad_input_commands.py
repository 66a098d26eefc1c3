"""
Bad input to the ``astop`` command line, as a table: each case runs the real entry point.

Every case must print exactly its one line on stderr, exit with code 2, and print no
traceback. ``{d}`` in arguments and lines is a scratch directory with the files below.
"""

import pathlib
import subprocess
import sys

import pytest

SQUARE12 = ('nodes:\n'
            + ''.join(f'  - {{id: {i}, x: {i}, y: 0, start: true}}\n' for i in range(12))
            + ''.join(f'  - {{id: {12 + i}, x: {i}, y: 1, value: 2}}\n' for i in range(12))
            + 'edges:\n' + ''.join(f'  - {{from: {i}, to: {12 + i}}}\n' for i in range(12))
            + ''.join(f'  - {{from: {12 + i}, to: {13 + i}}}\n' for i in range(11))
            + 'agents: [' + ', '.join(map(str, range(12))) + ']\n')
FILES = {
    'nonutf8.yaml': b'name: x\xff\n',
    'bomb.yaml': ('x: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]\n'
                  + ''.join(f'y{i}: &b{i} [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n'
                            for i in range(8))).encode(),
    'square12.yaml': SQUARE12.encode(),
    'dup.json': b'{"schema": "astop-policy", "schema": "x"}',
    'nf.yaml': b'kind: normal-form\npayoff: [[1, 0], [0, 1]]\nsymmetries: 5\n',
    'afile': b'',
}
NO_FILE = "no such graph file (a shipped graph is named without directory or suffix, e.g. 'fig3')"

#: (case, arguments, the one stderr line).
CASES = [
    ('missing path named like a shipped graph', ['train', '{d}/fig3.yaml'],
     f'astop: error: {{d}}/fig3.yaml: {NO_FILE}'),
    ('unknown graph name', ['train', 'fig4'],
     "astop: error: graph 'fig4': no shipped graph of that name (shipped: fig3, fig5); give a "
     'file path for another graph'),
    ('non-UTF-8 graph file', ['train', '{d}/nonutf8.yaml'],
     'astop: error: {d}/nonutf8.yaml: graph file is not UTF-8 text (byte 0xff at offset 7)'),
    ('YAML alias bomb', ['train', '{d}/bomb.yaml'],
     'astop: error: {d}/bomb.yaml: line 1, column 4: YAML anchors (&a) are not allowed'),
    ('12x12 graph file (64.9 TiB)', ['train', '{d}/square12.yaml'],
     'astop: error: {d}/square12.yaml: 12 agents on 12 locations make 12^12 = 8916100448256 '
     'joint actions, more than the limit of 16777216 (2^24) a game can be trained with'),
    ('12x12 Table 1 cell', ['table1', '--cells', '12x12'],
     'astop: error: --cells 12x12: 12 agents on 12 locations make 12^12 = 8916100448256 joint '
     'actions, more than the limit of 16777216 (2^24) a game can be trained with'),
    ('malformed cells', ['table1', '--cells', '2x5x7'],
     "astop: error: --cells must look like '2x5,3x7' (robots x locations), got '2x5x7'"),
    ('400-digit seed', ['train', 'fig3', '--seed', '9' * 400],
     "astop train: error: argument --seed: must be a 64-bit integer, got '" + '9' * 39
     + "... (362 more characters) (see 'astop train --help')"),
    ('infinite float option', ['train', 'fig3', '--samples-per-action', 'inf'],
     "astop train: error: argument --samples-per-action: must be a finite number, got 'inf' "
     "(see 'astop train --help')"),
    ('too many iterations', ['train', 'fig3', '--iterations', '100000000000'],
     'astop: error: fig3: 100000000000 training iterations, more than the limit of 1000000000 '
     '(lower --iterations or --samples-per-action)'),
    ('policy id that is a path', ['train', 'fig3', '--policy-id', '../x'],
     "astop: error: policy id '../x' must be 1 to 200 letters, digits, '_', '-' or '.' (it "
     'names the policy file)'),
    ('too many workers', ['table1', '--workers', '100000'],
     "astop table1: error: argument --workers: must be an integer in 1..64, got '100000' (see "
     "'astop table1 --help')"),
    ('no seeds', ['policies', '--seeds', '0'],
     "astop policies: error: argument --seeds: must be an integer in 1..10000, got '0' (see "
     "'astop policies --help')"),
    ('policy file with a duplicate key', ['crossplay', '{d}/dup.json'],
     "astop: error: {d}/dup.json: duplicate key 'schema'"),
    ('game file with bad symmetries', ['train', '{d}/nf.yaml'],
     "astop: error: {d}/nf.yaml: 'symmetries' must be a list of action permutations (lists of "
     'integers)'),
    ('output folder that is a file', ['table1', '--graphs', '1', '--cells', '2x5', '--out',
                                      '{d}/afile'],
     'astop: error: {d}/afile: exists and is not an empty folder; a run never writes into an '
     'existing output folder (give a new --out, or none for a new out/table1/<date>-<time>)'),
    ('output folder that holds files', ['reproduce', '--quick', '--out', '{d}'],
     'astop: error: {d}: exists and is not an empty folder; a run never writes into an '
     'existing output folder (give a new --out, or none for a new out/reproduce/<date>-<time>)'),
    ('policy file that exists', ['train', 'fig3', '--seed', '1', '-o', '{d}/afile'],
     'astop: error: {d}/afile: cannot create it (it exists, and an output file is never '
     'overwritten)'),
    ('unknown command', ['tran'],
     "astop: error: argument command: invalid choice: 'tran' (choose from 'train', 'crossplay', "
     "'reproduce', 'demo', 'table1', 'verify', 'policies', 'bench') (see 'astop --help')"),
]


@pytest.fixture(scope='module')
def scratch(tmp_path_factory) -> pathlib.Path:
    """Return a directory with the files of the cases."""
    d = tmp_path_factory.mktemp('bad_input')
    for name, data in FILES.items():
        (d / name).write_bytes(data)
    return d


@pytest.mark.parametrize('args, line', [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_astop_command(scratch, tmp_path, args, line):
    argv = [a.format(d=scratch) for a in args]
    proc = subprocess.run([sys.executable, '-m', 'astop_policy.cli'] + argv, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert 'Traceback' not in proc.stderr
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [line.format(d=scratch)]
    assert list(tmp_path.iterdir()) == []  # nothing written
