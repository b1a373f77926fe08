"""Test set-up: import the packages from src/ so tests always exercise the sources."""

import os
import sys

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for _pkg in ('airgait_control', 'airgait_sim', 'airgait_hw', 'airgait_bringup'):
    _path = os.path.join(_ROOT, 'src', _pkg)
    if _path not in sys.path:
        sys.path.insert(0, _path)

REPO_ROOT = _ROOT
CONFIG_DIR = os.path.join(_ROOT, 'config')
