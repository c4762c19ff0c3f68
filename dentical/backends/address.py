"""``HOST[:PORT]`` as the device options take it (``--robot``, ``--ft``), in one place."""

from __future__ import annotations

from dentical.errors import InputError

__all__ = ["split_address"]


def split_address(text: str, default_port: int, option: str) -> tuple[str, int]:
    """Split ``HOST[:PORT]`` (``[v6]:PORT`` for IPv6) into host and port.

    Raises
    ------
    InputError
        An empty host or a port that is not 1..65535, naming ``option``.
    """
    text = text.strip()
    host, port = text, default_port
    if text.startswith("["):
        host, _, rest = text[1:].partition("]")
        if rest:
            port = rest.lstrip(":")
    elif text.count(":") == 1:
        host, port = text.split(":")
    if not host:
        raise InputError(f"{option} {text!r}: expected HOST[:PORT]")
    try:
        port = int(port)
    except ValueError:
        raise InputError(f"{option} {text!r}: port {port!r} is not a number") from None
    if not 1 <= port <= 65535:
        raise InputError(f"{option} {text!r}: port {port} is not 1..65535")
    return host, port
