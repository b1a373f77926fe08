"""Results folders and the failure type shared by every `airgait` tool."""

import datetime
import os


def results_folder(root, label):
    """Create and return ``root/<UTC timestamp>-label`` (a new folder per run)."""
    stamp = datetime.datetime.now(datetime.UTC).strftime('%Y%m%dT%H%M%SZ')
    path = os.path.join(root, f'{stamp}-{label}')
    suffix = 1
    while os.path.exists(path):
        suffix += 1
        path = os.path.join(root, f'{stamp}-{label}-{suffix}')
    os.makedirs(path)
    return path


class ToolError(RuntimeError):
    """A tool could not do its job (a node died, nothing commanded...); the message says why.

    ``airgait`` prints it as one line and exits with status 1.
    """
