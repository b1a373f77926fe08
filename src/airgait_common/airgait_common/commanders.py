"""The one-commander rule over the publishers of the pressure command (ROS-free).

Anyone on the DDS domain can publish ``pressure_command``; the regulators must be driven by
one controller only, the way ros2_control lets one controller claim a command interface.
hw_bridge and sim_plant keep the same rule with this one class: the publisher alone on the
topic claims it, and while any other publishes, every command is refused (messages carry
no publisher id in this rclpy, so each of them is suspect) and the command guard holds,
then ramps to safe, as on any command loss.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

#: ``(node name, endpoint gid)`` of a ``pressure_command`` publisher.
Publisher = tuple[str, bytes]
#: How often (s) the nodes take the topic's publishers from the graph; a publisher that
#: appears in between is caught by the per-message publisher count.
COMMANDER_CHECK_S = 0.05


class Log(Protocol):
    """Where a ROS-free safety component reports (an rclpy logger fits)."""

    def info(self, message: str) -> object:
        """Report a state change."""

    def warning(self, message: str) -> object:
        """Report something an operator should notice."""

    def error(self, message: str) -> object:
        """Report a fault (an intruder, an e-stop, a device failure)."""


class Commanders:
    """The one-commander rule over the publishers of the pressure command.

    The publisher that is alone on the topic claims it; while any other publishes, every
    command is refused.

    Parameters
    ----------
    log : Log
        Where claims, departures and intruders are reported.

    Attributes
    ----------
    commander : tuple of (str, bytes) or None
        ``(node name, endpoint gid)`` of the claimed publisher.
    others : tuple of str
        Names of the other publishers now on the topic, sorted.
    """

    def __init__(self, log: Log):
        self._log = log
        self.commander: Publisher | None = None
        self.others: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        """The commander's node name, '' if none is claimed."""
        return self.commander[0] if self.commander else ''

    def update(self, publishers: Sequence[Publisher]) -> None:
        """Take the publishers now on the topic: claim the sole one, note the others.

        A publisher is its endpoint gid: the graph can list an endpoint before it knows
        the node that owns it (``_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_``), and the
        claim then only takes the name when it arrives.
        """
        claimed = self.commander
        if claimed is not None:
            now = next((p for p in publishers if p[1] == claimed[1]), None)
            if now is None:
                self._log.warning(
                    f'commander {claimed[0]} left pressure_command; the '
                    'next sole publisher may claim it'
                )
            elif now[0] != claimed[0]:
                self._log.info(f'commander: {now[0]} (was listed as {claimed[0]})')
            claimed = self.commander = now
        if claimed is None and len(publishers) == 1:
            claimed = self.commander = publishers[0]
            self._log.info(f'commander: {claimed[0]} (the only publisher of pressure_command)')
        gid = claimed[1] if claimed else None
        others = tuple(sorted(name for name, g in publishers if g != gid))
        if others != self.others:
            if others:
                self._log.error(
                    f'pressure_command has other publishers ({", ".join(others)}) besides '
                    f'the commander {claimed[0] if claimed else "(none yet)"}: every command '
                    'is refused until only one publisher remains'
                )
            elif self.others:
                self._log.warning('pressure_command has one publisher again: commands accepted')
            self.others = others

    def refusal(self, n_publishers: int) -> str | None:
        """Why a command that arrived with ``n_publishers`` on the topic is refused, or None.

        The count is taken per message, so a publisher the periodic :meth:`update` has not
        seen yet is caught at its first message.
        """
        if self.others or n_publishers > 1:
            return f'pressure_command has {n_publishers} publishers: one commander only'
        return None
