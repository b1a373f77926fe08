"""Trial folders: names, notes, listing and the paths a request may reach (no ROS)."""

import datetime
import os

import pytest

from airgait_bringup.console import trials
from airgait_common.errors import InputError


@pytest.mark.parametrize(
    ('name', 'expected'),
    [('subject01', 'subject01'), ('s 01 2s', 's_01_2s'), ('  a.b-c_d ', 'a.b-c_d')],
)
def test_good_names(name, expected):
    assert trials.check_name(name) == expected


@pytest.mark.parametrize(
    'name', ['', '..', '.hidden', 'a/b', '../x', 'x' * 65, None, 3, 'é', 'a\nb']
)
def test_bad_names_are_refused_with_the_rule(name):
    with pytest.raises(InputError, match='trial name'):
        trials.check_name(name)


def test_notes():
    assert trials.check_notes(None) == ''
    assert trials.check_notes('ok') == 'ok'
    with pytest.raises(InputError):
        trials.check_notes('x' * (trials.MAX_NOTES + 1))
    with pytest.raises(InputError):
        trials.check_notes(5)


def test_folders_list_newest_first_and_paths_stay_inside(tmp_path):
    root = str(tmp_path)
    t1 = datetime.datetime(2026, 1, 2, 3, 4, 5, tzinfo=datetime.UTC)
    a = trials.new_folder(root, 'first', now=t1)
    b = trials.new_folder(root, 'second', now=t1 + datetime.timedelta(seconds=1))
    with pytest.raises(FileExistsError):
        trials.new_folder(root, 'first', now=t1)
    trials.write_meta(a, {'name': 'first'})
    trials.write_meta(b, {'name': 'second'})
    os.makedirs(os.path.join(root, 'not-a-trial'))
    (tmp_path / 'broken').mkdir()
    (tmp_path / 'broken' / trials.META).write_text('{not json')
    listed = trials.list_trials(root)
    assert [t['name'] for t in listed] == ['second', 'first']
    assert not listed[0]['has_figure']
    os.makedirs(os.path.join(b, 'report'))
    with open(os.path.join(b, 'report', 'excursion.png'), 'wb') as handle:
        handle.write(b'png')
    assert trials.list_trials(root)[0]['has_figure']
    trial_id = os.path.basename(b)
    assert trials.trial_path(root, trial_id, 'report', 'excursion.png')
    (tmp_path.parent / 'secret.png').write_bytes(b'x')
    for bad in ('..', '../' + tmp_path.name, '.', trial_id + '/..', 'nope'):
        assert trials.trial_path(root, bad, 'report', 'excursion.png') is None
    assert trials.trial_path(root, trial_id, '..', '..', '..', 'secret.png') is None
    assert trials.list_trials(str(tmp_path / 'missing')) == []


def test_report_of_a_folder_without_a_bag_says_why(tmp_path):
    figures = trials.make_report(str(tmp_path))
    assert 'error' in figures and figures['error']
