"""Link each test of tests/ into the test/ folder of the package it belongs to.

    python tools/link_package_tests.py            # (re)make the links
    python tools/link_package_tests.py --check    # exit 1 if a link is missing or stale

``colcon test`` runs each package's ``test/``; ``make test`` runs ``tests/`` once.  The
tests live once, in ``tests/``; ``src/<package>/test/<folder>/<file>`` is a relative
symlink to ``tests/<folder>/<file>``.  A test belongs to the highest of our packages it
imports (its helper modules included): ``tests/console/`` to airgait_bringup, a test that
starts nodes or an rclpy context to airgait_bringup (or higher), and a test of the
repository itself (no package import) to airgait_bringup.  Helper modules and data folders
are linked next to every test that uses them, and ``tests/conftest.py`` into every
``test/``.
"""

import argparse
import ast
import os
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
TESTS = ROOT / 'tests'
SRC = ROOT / 'src'
#: Our Python packages, bottom first (tests/test_package_deps.py checks the order).
LAYERS = (
    'airgait_common',
    'airgait_control',
    'airgait_sim',
    'airgait_hw',
    'airgait_bringup',
)
#: Imports that make a test a graph test (nodes, an rclpy context, the messages).
GRAPH = {'rclpy', 'airgait_msgs'}
#: Tests whose package is not the one their imports name.
OWNER = {
    # Checks every node's spec, the console's included.
    'test_param_spec.py': 'airgait_bringup',
}


def module_imports(path):
    """The top-level names the Python file ``path`` imports (absolute imports), in order."""
    names = []
    for node in ast.walk(ast.parse(pathlib.Path(path).read_text(encoding='utf-8'))):
        if isinstance(node, ast.Import):
            names += [a.name.split('.')[0] for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module.split('.')[0])
    return names


def _helper(path, top):
    """The helper module ``top`` that the test ``path`` imports, or None.

    Next to the test, else at the root of tests/ (pytest puts both on the path).
    """
    if top == 'conftest':
        return None
    for folder in (path.parent, TESTS):
        helper = folder / f'{top}.py'
        if helper.exists():
            return helper
    return None


def _imports(path, seen=None):
    """Top-level names ``path`` imports, through the helper modules it imports."""
    seen = set() if seen is None else seen
    if path in seen:
        return set()
    seen.add(path)
    found = set()
    for top in module_imports(path):
        found.add(top)
        helper = _helper(path, top)
        if helper is not None:
            found |= _imports(helper, seen)
    return found


def owner(path):
    """The package whose ``test/`` runs the test file ``path`` (in tests/)."""
    if path.name in OWNER:
        return OWNER[path.name]
    rel = path.relative_to(TESTS)
    if rel.parts[0] == 'console':
        return 'airgait_bringup'
    imports = _imports(path)
    ours = [p for p in LAYERS if p in imports]
    if imports & GRAPH or not ours:
        ours.append('airgait_bringup')
    return max(ours, key=LAYERS.index)


def wanted_links():
    """{link path: target path} of every link the packages' test/ folders should hold."""
    links = {}
    for path in sorted(TESTS.rglob('test_*.py')):
        package = owner(path)
        rel = path.relative_to(TESTS)
        links[SRC / package / 'test' / rel] = path
        # Helper modules (next to it or at tests/'s root) and data folders next to it.
        for top in _imports(path):
            helper = _helper(path, top)
            if helper is not None:
                links[SRC / package / 'test' / helper.relative_to(TESTS)] = helper
        data = path.parent / 'data'
        if data.is_dir():
            links[SRC / package / 'test' / rel.parent / 'data'] = data
    for package in LAYERS:
        links[SRC / package / 'test' / 'conftest.py'] = TESTS / 'conftest.py'
    return links


def _current():
    found = {}
    for package in LAYERS:
        base = SRC / package / 'test'
        if not base.is_dir():
            continue
        for root, dirs, files in os.walk(base):
            for name in dirs + files:
                link = pathlib.Path(root, name)
                if link.is_symlink():
                    found[link] = link.resolve()
    return found


def problems():
    """What differs between the links there are and the links there should be."""
    want = {link: target.resolve() for link, target in wanted_links().items()}
    have = _current()
    out = [f'missing: {link.relative_to(ROOT)}' for link in sorted(set(want) - set(have))]
    out += [f'stale: {link.relative_to(ROOT)}' for link in sorted(set(have) - set(want))]
    out += [
        f'wrong target: {link.relative_to(ROOT)}'
        for link in sorted(set(want) & set(have))
        if want[link] != have[link]
    ]
    return out


def write():
    """Make every wanted link and remove the stale ones."""
    want = wanted_links()
    for link in set(_current()) - set(want):
        link.unlink()
    for link, target in want.items():
        link.parent.mkdir(parents=True, exist_ok=True)
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(os.path.relpath(target, link.parent))


def main(argv=None):
    """Make the links, or check them with ``--check``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--check', action='store_true', help='only report what differs')
    args = parser.parse_args(argv)
    if args.check:
        found = problems()
        for line in found:
            print(line)
        return 1 if found else 0
    write()
    return 0


if __name__ == '__main__':
    sys.exit(main())
