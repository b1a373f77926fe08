"""Start and stop a graph of AIRGAIT nodes, each in its own process (what `ros2 launch` does).

This machine's ROS wheels have no ``launch``; :class:`NodeGraph` runs the installed
executables (``install/<pkg>/lib/<pkg>/<exe>``, exactly what ``ros2 run`` runs) with
``--ros-args --params-file``.  Every child asks the kernel to send it SIGTERM if this
process dies, so no node outlives the tool that started it, and it is stopped with
SIGTERM (rclpy's clean shutdown path) before anything stronger.
"""

import ctypes
import os
import signal
import subprocess
import threading
import time

from airgait_bringup.domain import claim_graph_domain

_PR_SET_PDEATHSIG = 1


def _die_with_parent():
    """Run in the child before exec: get SIGTERM when the parent goes away (Linux)."""
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:  # not Linux: the parent's own cleanup still applies
        pass


def executable(package, name):
    """Path of an installed node executable, as ``ros2 run package name`` would find it."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError as exc:
        raise FileNotFoundError(
            f'package {package!r} is not installed: build the workspace and `source ./activate`'
        ) from exc
    path = os.path.join(prefix, 'lib', package, name)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'{path}: not an executable (is the workspace built?)')
    return path


class NodeSpec:
    """One node to start: package, executable, params files and single overrides."""

    def __init__(self, package, name, params_files=(), overrides=None):
        self.package = package
        self.name = name
        self.params_files = list(params_files)
        self.overrides = dict(overrides or {})

    def command(self):
        """The argv that starts this node."""
        argv = [executable(self.package, self.name), '--ros-args']
        for path in self.params_files:
            argv += ['--params-file', path]
        for key, value in self.overrides.items():
            if isinstance(value, bool):
                value = 'true' if value else 'false'
            argv += ['-p', f'{key}:={value}']
        return argv


class NodeGraph:
    """A set of node processes with logs in ``log_dir``; use as a context manager.

    ``prefix``: argv put before every node's command (e.g. ``ip netns exec NAME``, which
    execs the node in place, so the process started is still the node).
    """

    def __init__(self, specs, log_dir, env=None, prefix=()):
        self.specs = list(specs)
        self.log_dir = log_dir
        self.env = dict(os.environ if env is None else env)
        self.prefix = list(prefix)
        self.procs = {}
        self._logs = {}
        self.domain = None

    def start(self):
        """Start every node on the environment's ROS domain, claimed for it.

        Raises
        ------
        FileNotFoundError
            An executable is missing.
        airgait_bringup.domain.DomainBusyError
            Another graph runs on that domain (nothing is started).
        """
        commands = [(spec.name, self.prefix + spec.command()) for spec in self.specs]
        self.domain = claim_graph_domain(self.env)
        os.makedirs(self.log_dir, exist_ok=True)
        for name, argv in commands:
            log = open(os.path.join(self.log_dir, f'{name}.log'), 'wb')  # noqa: SIM115
            self._logs[name] = log
            # Own session: a Ctrl-C in the terminal reaches only this tool, which then
            # stops the nodes in order instead of interrupting them mid-import.
            self.procs[name] = subprocess.Popen(
                argv,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=self.env,
                start_new_session=True,
                preexec_fn=_die_with_parent,
            )
        return self

    def dead(self):
        """Names and exit codes of nodes that have already exited."""
        return {name: p.returncode for name, p in self.procs.items() if p.poll() is not None}

    def log_tail(self, name, lines=15):
        """The last lines a node printed."""
        path = os.path.join(self.log_dir, f'{name}.log')
        try:
            with open(path, encoding='utf-8', errors='replace') as handle:
                return ''.join(handle.readlines()[-lines:])
        except OSError:
            return ''

    def stop(self, timeout_s=10.0):
        """SIGTERM every node, wait, then SIGKILL what is left; return the exit codes."""
        for p in self.procs.values():
            if p.poll() is None:
                _signal(p, signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for p in self.procs.values():
            remaining = max(deadline - time.monotonic(), 0.1)
            try:
                p.wait(remaining)
            except subprocess.TimeoutExpired:
                _signal(p, signal.SIGKILL)
                p.wait()
        for log in self._logs.values():
            log.close()
        return {name: p.returncode for name, p in self.procs.items()}

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
        return False


def _signal(proc, sig):
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        try:
            proc.send_signal(sig)
        except ProcessLookupError:
            pass


_STOP = threading.Event()


def install_sigterm_as_interrupt():
    """SIGINT and SIGTERM raise KeyboardInterrupt here, and stay remembered.

    The interrupt can land inside rclpy's wait, which does not always let it through;
    the flag makes :func:`check_stop` raise it again at the tool's next loop iteration,
    so a Ctrl-C is never lost.
    """

    def handler(signum, frame):
        _STOP.set()
        raise KeyboardInterrupt

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)


def check_stop():
    """Raise KeyboardInterrupt if SIGINT or SIGTERM arrived (see install_sigterm_as_interrupt)."""
    if _STOP.is_set():
        raise KeyboardInterrupt


def spin_once(executor, timeout_sec):
    """``executor.spin_once``, with a Ctrl-C that landed inside rclpy reported as one.

    A KeyboardInterrupt raised by the handler above while rclpy's C++ code is taking a
    message comes out of pybind11 as a RuntimeError ("Unable to convert call argument");
    once a stop was asked that is the interrupt, not a failure.
    """
    try:
        executor.spin_once(timeout_sec=timeout_sec)
    except RuntimeError:
        if _STOP.is_set():
            raise KeyboardInterrupt from None
        raise
