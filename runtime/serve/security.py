"""Who may reach ``amble serve``: this machine by default; anyone else only with a token."""

from __future__ import annotations

import ipaddress
import secrets
from collections.abc import Sequence

from runtime.base.errors import InputError


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a name: it may resolve to anything


def check_exposure(host: str, token: str | None, ports: Sequence[tuple[str, int]]) -> str | None:
    """The token the servers require (None: none), after refusing a port out of range, two servers on one
    port and a token too short to guess at. Any host but a loopback one requires a token: one is generated
    when none is given (the caller prints it)."""
    for option, port in ports:
        if not 0 <= port <= 65535:
            raise InputError(f"{option} {port}: a port is 0..65535 (0: any free one)")
    taken = [p for _, p in ports if p]
    if len(set(taken)) < len(taken):
        raise InputError(f"{' and '.join(o for o, _ in ports)} name the same port {taken[0]}; give each its own")
    if token is not None and (len(token) < 12 or not token.isprintable() or " " in token):
        raise InputError("--token: at least 12 printable characters without spaces (or leave it out: one is "
                         "generated for a --host other than 127.0.0.1)")
    if token is None and not is_loopback(host):
        token = secrets.token_urlsafe(18)
    return token
