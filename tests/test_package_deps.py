"""Every package declares what it imports, and depends downward only.

`colcon build --packages-up-to X` and rosdep install only what package.xml names, so an
undeclared import works in the full workspace and breaks everywhere else.
"""

import importlib.util
import os
import pathlib
import sys
import xml.etree.ElementTree as ET

import pytest
from conftest import REPO_ROOT

SRC = pathlib.Path(REPO_ROOT, 'src')
# Python import name -> rosdep key (an independent table, not read from package.xml).
ROSDEP = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'serial': 'python3-serial',
    'matplotlib': 'python3-matplotlib',
    'tqdm': 'python3-tqdm',
    'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis',
    'sympy': 'python3-sympy',
}
# Imports with no rosdep key: package.xml names them in a `<!-- pip: NAME -->` comment.
PIP_ONLY = {'rosbags', 'nidaqmx', 'osqp', 'selenium', 'playwright'}
# Our packages, bottom first: each may depend only on the ones before it.
LAYERS = [
    'airgait_msgs',
    'airgait_common',
    'airgait_control',
    'airgait_sim',
    'airgait_hw',
    'airgait_bringup',
]
PYTHON_PACKAGES = sorted(p.parent.name for p in SRC.glob('*/setup.py'))


def _tool(name):
    where = importlib.util.spec_from_file_location(name, SRC.parent / 'tools' / f'{name}.py')
    module = importlib.util.module_from_spec(where)
    where.loader.exec_module(module)
    return module


#: tools/link_package_tests.py: which package's test/ links which test, and the import
#: walker both use.
LINKS = _tool('link_package_tests')


def _declared(package):
    text = (SRC / package / 'package.xml').read_text(encoding='utf-8')
    root = ET.fromstring(text)
    deps = {
        e.text.strip()
        for tag in ('depend', 'exec_depend', 'build_depend', 'test_depend')
        for e in root.iter(tag)
    }
    pips = set()
    for line in text.splitlines():
        if 'pip:' in line and '<!--' in line:
            pips.update(w.strip(' ,-<>!') for w in line.split('pip:')[1].split())
    return deps, pips


def _imports(package):
    stdlib = set(sys.stdlib_module_names)
    found = {}
    # followlinks: a package's test/ links its tests from the repository's tests/.
    paths = [
        pathlib.Path(root, name)
        for root, _, names in os.walk(SRC / package, followlinks=True)
        for name in names
        if name.endswith('.py')
    ]
    for path in sorted(paths):
        # test/conftest.py is the repository's shared test set-up (tests/conftest.py,
        # linked): its imports are optional probes and helpers; each test's own imports
        # are checked here.
        if (
            path.name == 'setup.py'
            or path.relative_to(SRC / package).parts[:1] == ('test',)
            and path.name == 'conftest.py'
        ):
            continue
        for top in LINKS.module_imports(path):
            # A test's helper module, next to it or at the root of test/ (tests/'s own).
            test_root = SRC / package / 'test'
            local = (path.parent / f'{top}.py').exists() or (
                path.is_relative_to(test_root) and (test_root / f'{top}.py').exists()
            )
            if top not in stdlib and top != 'conftest' and not local:
                found.setdefault(top, str(path.relative_to(SRC)))
    return found


def test_every_python_package_is_checked():
    assert {
        'airgait_common',
        'airgait_control',
        'airgait_sim',
        'airgait_hw',
        'airgait_bringup',
    } <= set(PYTHON_PACKAGES)


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_imports_are_declared(package):
    deps, pips = _declared(package)
    missing = []
    for top, where in sorted(_imports(package).items()):
        if top == package:
            continue
        if top in PIP_ONLY:
            ok = top in pips
        else:
            ok = ROSDEP.get(top, top) in deps
        if not ok:
            missing.append(f'{top} (imported in {where})')
    assert not missing, f'{package}/package.xml does not declare: {missing}'


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_dependencies_point_downward(package):
    deps, _ = _declared(package)
    if package not in LAYERS:
        pytest.fail(f'{package}: add it to LAYERS in this test')
    level = LAYERS.index(package)
    ours = {d for d in deps if d.startswith('airgait_')}
    upward = sorted(d for d in ours if d not in LAYERS[:level])
    assert not upward, f'{package} depends on {upward}, which are not below it'


def test_sim_and_hw_are_independent():
    sim, _ = _declared('airgait_sim')
    hw, _ = _declared('airgait_hw')
    assert 'airgait_hw' not in sim and 'airgait_sim' not in hw


def test_every_test_runs_under_colcon_test_in_exactly_one_package():
    """Each tests/**/test_*.py is linked from one package's test/ (colcon test runs it)."""
    tests = pathlib.Path(REPO_ROOT, 'tests')
    owners = {}
    for package in PYTHON_PACKAGES:
        base = SRC / package / 'test'
        assert base.is_dir(), f'{package} has no test/ folder'
        for root, _, names in os.walk(base, followlinks=True):
            for name in names:
                if name.startswith('test_') and name.endswith('.py'):
                    owners.setdefault(pathlib.Path(root, name).resolve(), []).append(package)
        setup_cfg = (SRC / package / 'setup.cfg').read_text(encoding='utf-8')
        assert 'testpaths = test' in setup_cfg, package
    expected = {p.resolve() for p in tests.rglob('test_*.py')}
    assert set(owners) == expected, set(owners) ^ expected
    twice = {str(p): o for p, o in owners.items() if len(o) > 1}
    assert not twice, twice


def test_the_package_test_links_are_current():
    """What tools/link_package_tests.py would make is what is there (run it after a move)."""
    assert LINKS.LAYERS == tuple(p for p in LAYERS if p in PYTHON_PACKAGES)
    assert LINKS.problems() == [], 'run python tools/link_package_tests.py'
