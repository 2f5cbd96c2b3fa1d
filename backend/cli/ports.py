"""Refuse a taken port before start-up, naming the flag and variable that choose another.

uvicorn finds a taken HTTP port only after the whole service has started (migrations, worker,
3D view) and then exits 3 with a bare `[Errno 98]`; viser quietly moves to the next free port.
Both ports are tried here first, bound the way each server binds them.
"""

from __future__ import annotations

import errno
import socket


class PortTakenError(RuntimeError):
    """A port the service needs is already in use."""


def port_is_free(host: str, port: int) -> bool:
    """Whether a TCP listener could bind (host, port) now (SO_REUSEADDR, as uvicorn binds).

    Raises OSError for another failure (an address this machine does not have, say).
    """
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                return False
            raise
    return True


def check_ports(host: str, http_port: int, viser_port: int, view_host: str) -> None:
    """Raise PortTakenError for the first of the service's ports that is taken (viser_port 0:
    no 3D view, nothing to check)."""
    wanted = [(host, http_port, "HTTP", "--port", "ANTRUM_HTTP_PORT", "PORT")]
    if viser_port != 0:
        wanted.append(
            (view_host, viser_port, "3D view", "--viser-port", "ANTRUM_VISER_PORT", "VISER_PORT")
        )
    for bind_host, port, what, flag, env, make_var in wanted:
        if not port_is_free(bind_host, port):
            extra = " (0 turns the 3D view off)" if what == "3D view" else ""
            raise PortTakenError(
                f"the {what} port {port} on {bind_host} is already in use (another antrum serve, "
                f"or another program): choose a free one with {flag} N, {env}=N, or "
                f"`make run {make_var}=N`{extra}"
            )
