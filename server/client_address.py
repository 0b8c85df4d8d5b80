"""Which address a request comes from, believing ``X-Forwarded-For`` only from trusted proxies.

``giveway serve`` runs uvicorn without its proxy-header rewriting (which trusts any local
peer); the app reads the header itself. The peer is the client unless it is one of
``GIVEWAY_TRUSTED_PROXIES``; then the header is read from the right, skipping further
trusted proxies, and the first other address is the client. Throttling and rate limits
key on this address.
"""

from __future__ import annotations

from collections.abc import Sequence
from ipaddress import IPv4Network, IPv6Network, ip_address

from starlette.requests import HTTPConnection

Network = IPv4Network | IPv6Network


def _is_trusted(address: str, proxies: Sequence[Network]) -> bool:
    try:
        parsed = ip_address(address.strip())
    except ValueError:
        return False
    return any(parsed in network for network in proxies)


def client_address(connection: HTTPConnection, proxies: Sequence[Network]) -> str:
    """The client's address for ``connection`` (a request or a WebSocket)."""
    peer = connection.client.host if connection.client else "unknown"
    if not proxies or not _is_trusted(peer, proxies):
        return peer
    forwarded = ",".join(connection.headers.getlist("x-forwarded-for"))
    hops = [hop.strip() for hop in forwarded.split(",") if hop.strip()]
    for hop in reversed(hops):
        if not _is_trusted(hop, proxies):
            return hop[:64]
    return hops[0][:64] if hops else peer
