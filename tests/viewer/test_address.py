"""Where the viewer listens: loopback by default, a warning for any other host, checked options."""

from __future__ import annotations

import socket

import pytest

from dexskill.core.errors import ConfigError
from dexskill.viewer import BindAddress, ViewerServer, is_loopback
from dexskill.viewer.address import url


@pytest.mark.parametrize(
    ("host", "local"),
    [
        ("127.0.0.1", True),
        ("127.3.2.1", True),
        ("::1", True),
        ("localhost", True),
        ("0.0.0.0", False),
        ("::", False),
        ("192.168.1.20", False),
        ("example.org", False),
    ],
)
def test_only_loopback_counts_as_local(host: str, local: bool) -> None:
    assert is_loopback(host) is local
    assert (BindAddress(host).warning() is None) is local


def test_the_default_is_loopback_and_another_host_is_warned_about() -> None:
    assert BindAddress().host == "127.0.0.1"
    warning = BindAddress("0.0.0.0", 8123).warning()
    assert warning is not None and "0.0.0.0" in warning and "8123" in warning


@pytest.mark.parametrize(
    ("host", "port", "option"),
    [
        ("a b", 8080, "--host"),
        ("", 8080, "--host"),
        ("127.0.0.1", 80, "--port"),
        ("127.0.0.1", 70000, "--port"),
    ],
)
def test_a_bad_host_or_port_names_its_option(host: str, port: int, option: str) -> None:
    with pytest.raises(ConfigError, match=option):
        BindAddress(host, port)


def test_a_busy_port_moves_on_to_a_free_one_on_loopback_only() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = taken.getsockname()[1]
        if busy < 1024 or busy > 65534:
            pytest.skip(f"the OS gave port {busy}, outside the range the option allows")
        with ViewerServer(BindAddress(port=busy)) as server:
            assert server.port != busy
            assert server.url == url("127.0.0.1", server.port) == f"http://127.0.0.1:{server.port}/"
            listening = _listening_on(server.port)
            assert listening and all(ip == "127.0.0.1" for ip in listening), listening


def _listening_on(port: int) -> list[str]:
    """The IPv4 addresses with a socket listening on ``port`` (from /proc/net/tcp)."""
    found = []
    with open("/proc/net/tcp") as f:
        next(f)
        for line in f:
            local, state = line.split()[1], line.split()[3]
            hex_ip, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:
                found.append(socket.inet_ntoa(bytes.fromhex(hex_ip)[::-1]))
    return found
