"""Where the shipped configuration lives, and reading it (ROS-free).

One resolver for every package and tool: ``$AIRGAIT_CONFIG_DIR`` when set, else the
repository's ``config/`` when this code runs from the source tree, else the
``config/`` share that ``airgait_bringup`` installs.  Code and configuration therefore
always come from the same tree.
"""

import os

import yaml

from .errors import ConfigError

ENV_VAR = 'AIRGAIT_CONFIG_DIR'
# The package whose share holds the installed copy of config/.
SHARE_PACKAGE = 'airgait_bringup'


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that rejects a key given twice in one mapping.

    Plain YAML keeps the last value silently, so a pasted second ``hip_flexor:`` block
    would quietly replace the first.
    """

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key_node, _ in node.value:
                if key_node.tag == 'tag:yaml.org,2002:merge':
                    continue  # `<<:` merges may be overridden by explicit keys
                key = self.construct_object(key_node, deep=deep)
                try:
                    first = seen.setdefault(key, key_node.start_mark)
                except TypeError:
                    continue  # unhashable: the base class reports it
                if first is not key_node.start_mark:
                    raise yaml.constructor.ConstructorError(
                        'while constructing a mapping',
                        node.start_mark,
                        f'found duplicate key {key!r} (first given on line {first.line + 1})',
                        key_node.start_mark,
                    )
        return super().construct_mapping(node, deep)


def read_yaml(path: str) -> dict:
    """Read a YAML file whose top level is a mapping.

    Raises
    ------
    ConfigError
        If the file is missing or unreadable, is not valid YAML (the message gives the
        parser's line and column), gives a key twice in one mapping or is not a mapping.
    """
    if not os.path.isfile(path):
        raise ConfigError(f'{path}: no such file')
    try:
        with open(path, encoding='utf-8') as handle:
            data = yaml.load(handle, Loader=_UniqueKeyLoader)  # a SafeLoader: no tags
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: malformed YAML: {exc}') from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f'{path}: cannot read the file ({exc})') from exc
    if not isinstance(data, dict):
        raise ConfigError(
            f'{path}: expected a mapping at the top level, got {type(data).__name__}'
        )
    return data


def _source_tree_config():
    here = os.path.dirname(os.path.abspath(__file__))
    # src/airgait_common/airgait_common -> the repository root
    path = os.path.normpath(os.path.join(here, '..', '..', '..', 'config'))
    marker = os.path.join(here, '..', 'package.xml')
    return path if os.path.isfile(marker) and os.path.isdir(path) else None


def _installed_config():
    try:
        from ament_index_python.packages import get_package_share_directory

        path = os.path.join(get_package_share_directory(SHARE_PACKAGE), 'config')
    except Exception:  # noqa: BLE001 - no ament index, or the package is not installed
        return None
    return path if os.path.isdir(path) else None


def config_dir() -> str:
    """The folder holding the shipped configuration (see the module docstring).

    Raises
    ------
    ConfigError
        If ``$AIRGAIT_CONFIG_DIR`` names no folder, or no config folder is found.
    """
    env = os.environ.get(ENV_VAR)
    if env:
        if not os.path.isdir(env):
            raise ConfigError(f'{ENV_VAR}={env!r}: no such folder')
        return env
    for path in (_source_tree_config(), _installed_config()):
        if path:
            return path
    raise ConfigError(
        f'no config folder found: set {ENV_VAR} or build the workspace '
        f'(the {SHARE_PACKAGE} share holds the installed config/)'
    )


def resolve_config(path: str, default_name: str) -> str:
    """Return an existing config file: ``path`` itself, or ``default_name`` in :func:`config_dir`.

    Raises
    ------
    ConfigError
        If ``path`` is given but missing, or the default file is not in the config folder.
    """
    if path:
        if not os.path.isfile(path):
            raise ConfigError(f'config file not found: {path}')
        return path
    candidate = os.path.join(config_dir(), default_name)
    if not os.path.isfile(candidate):
        raise ConfigError(f'{candidate}: no such file')
    return candidate
