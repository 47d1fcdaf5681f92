"""A bad file or argument to a tool: one line naming it and exit 2, never a traceback."""
import subprocess
import sys

import pytest


@pytest.fixture(scope='module')
def bad(tmp_path_factory):
    d = tmp_path_factory.mktemp('bad')
    (d / 'binary.yaml').write_bytes(bytes(range(128, 256)))
    (d / 'utf16.yaml').write_bytes('duration: 5\n'.encode('utf-16'))
    (d / 'a_file').write_text('')
    return d


CASES = [
    ('eval', ['{d}/binary.yaml'], 'binary.yaml'),
    ('eval', ['{d}/utf16.yaml'], 'utf16.yaml'),
    ('eval', ['{d}'], 'a directory'),
    ('eval', ['high_dynamic', '--config', '{d}/binary.yaml'], 'binary.yaml'),
    ('eval', ['high_dynamic', '--set', 'mpc.horizon=[1'], 'mpc.horizon'),
    ('eval', ['high_dynamic', '--out', '{d}/a_file'], 'a_file'),
    ('config_cli', ['check', '{d}/binary.yaml'], 'binary.yaml'),
    ('config_cli', ['check', '{d}'], 'a directory'),
    ('demo', ['--scenario', '{d}/binary.yaml'], 'binary.yaml'),
    ('demo', ['--duration', '0'], '--duration'),
    ('demo', ['--params-file', '{d}/missing.yaml'], 'missing.yaml'),
    ('demo', ['--out', '{d}/a_file'], 'a_file'),
    ('demo', ['--scenario', 'two_uavs', '--uav-link', 'mavlink'], 'two_uavs'),
    ('eval', ['two_uavs'], '--uav'),
    ('eval', ['two_uavs', '--uav', 'ghost'], 'ghost'),
]


@pytest.mark.parametrize('tool,args,named', CASES)
def test_a_bad_file_or_argument_is_one_line_and_exit_2(bad, tool, args, named):
    proc = subprocess.run([sys.executable, '-m', f'coni_tracker.tools.{tool}',
                           *(a.format(d=bad) for a in args)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert 'Traceback' not in proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if 'error' in ln]
    assert len(errors) == 1 and named in errors[0], proc.stderr
