"""The viser server the viewer's pages hang on: bound where :class:`BindAddress` says, its URL known.

viser serves its own bundled client and nothing else over HTTP; every page of
dexskill adds scene nodes and GUI elements to it. viser's banner goes to
stderr, so that stdout keeps a command's ``--json`` document alone.
"""

from __future__ import annotations

import contextlib
import sys
from types import TracebackType

import viser

from dexskill.viewer.address import LOOPBACK, BindAddress, url


class ViewerServer:
    """A running viser server.

    Args:
        address: where to listen; a taken port moves on to the next free one.
        label: the page's title.
    """

    def __init__(self, address: BindAddress = LOOPBACK, *, label: str = "dexskill") -> None:
        self.address = address
        with contextlib.redirect_stdout(sys.stderr):
            self.viser = viser.ViserServer(host=address.host, port=address.port, label=label, verbose=False)
        self.viser.gui.configure_theme(control_width="large", show_logo=False)

    @property
    def port(self) -> int:
        """The port bound (the first free one from ``address.port``)."""
        return int(self.viser.get_port())

    @property
    def url(self) -> str:
        """The page's address."""
        return url(self.address.host, self.port)

    def n_clients(self) -> int:
        """Browsers connected now."""
        return len(self.viser.get_clients())

    def __enter__(self) -> ViewerServer:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()

    def stop(self) -> None:
        """Stop serving. Safe to call more than once."""
        with contextlib.redirect_stdout(sys.stderr):
            self.viser.stop()
