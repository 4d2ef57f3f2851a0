"""Where the viewer listens: loopback unless the user names another host, and the URL to print.

A host other than loopback is the user's explicit choice (``--host``); it gets a
warning, because the page drives the hand and anyone who reaches the port can
press its buttons.
"""

from __future__ import annotations

import ipaddress
import socket
from dataclasses import dataclass

from dexskill.core.config import as_int
from dexskill.core.errors import ConfigError

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
LOCAL_NAMES = frozenset({"localhost", "localhost.localdomain"})


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine's loopback interface only.

    Args:
        host: an IP address or a host name.

    Returns:
        True for 127.0.0.0/8, ::1 and ``localhost``; False for every other name or address,
        ``0.0.0.0`` (all interfaces) included.
    """
    if host.lower() in LOCAL_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class BindAddress:
    """A checked host and port to serve on.

    Attributes:
        host: the interface to bind.
        port: the first port to try, 1024 … 65535; the server moves on to the next free one.
    """

    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    def __post_init__(self) -> None:
        if not isinstance(self.host, str) or not self.host or any(c.isspace() for c in self.host):
            raise ConfigError(f"--host must be an IP address or host name, got {self.host!r}")
        as_int(self.port, "--port", minimum=1024, maximum=65535)

    @property
    def local(self) -> bool:
        """The host is loopback: only this machine reaches the page."""
        return is_loopback(self.host)

    def warning(self) -> str | None:
        """One line to print when the page is reachable from other machines; None on loopback."""
        if self.local:
            return None
        return (
            f"warning: --host {self.host} is not loopback: anyone who reaches port {self.port} "
            "on this machine can watch the run and press the console's buttons"
        )


def url(host: str, port: int) -> str:
    """The address a browser opens for a server bound to ``host``:``port``.

    Args:
        host: the bound interface; 0.0.0.0 and :: are shown as this machine's name.
        port: the bound port.

    Returns:
        ``http://HOST:PORT/``.
    """
    shown = socket.gethostname() if host in ("0.0.0.0", "::") else host
    if ":" in shown and not shown.startswith("["):
        shown = f"[{shown}]"
    return f"http://{shown}:{port}/"


LOOPBACK = BindAddress()
"""The default: 127.0.0.1, port 8080 or the next free one."""
