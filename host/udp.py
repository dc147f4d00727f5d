"""The host's UDP ends, written once: ``HOST:PORT`` addresses, receiving sockets (a multicast
group joined, or a unicast address bound) and sending sockets (multicast TTL and loopback
where the destination is a group). Used by the vision and referee receivers, the senders of
vision, referee and radio frames, and the simulator's server; :class:`DatagramSender` and
:class:`DatagramEnd` are the parts the vision and referee senders and receivers share."""

from __future__ import annotations

import ipaddress
import socket
import struct

__all__ = [
    "DatagramEnd",
    "DatagramRejected",
    "DatagramSender",
    "address_arg",
    "free_port",
    "is_multicast",
    "parse_address",
    "receiver_socket",
    "sender_socket",
]


class DatagramRejected(ValueError):
    """Bytes refused where they enter the host (a datagram or a log record); the message
    says why and ``kind`` names it for the receiver's counters.

    Attributes:
        kind: why, one of the receiver's reject kinds.
    """

    def __init__(self, message: str, kind: str = "decode") -> None:
        super().__init__(message)
        self.kind = kind


def is_multicast(address: str) -> bool:
    """Whether ``address`` is an IPv4/IPv6 multicast address (a host name is not)."""
    try:
        return ipaddress.ip_address(address).is_multicast
    except ValueError:
        return False


def parse_address(text: str, what: str) -> tuple[str, int]:
    """``"HOST:PORT"`` as ``(host, port)``: an IPv4 address or name, a port in 0..65535.

    Raises:
        ValueError: the text is not of that form (the message names ``what``).
    """
    host, sep, port = str(text).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"{what}: {text!r} is not HOST:PORT (a port in 0..65535)")
    return host, int(port)


def address_arg(what: str):
    """An argparse ``type`` for a ``HOST:PORT`` option named ``what`` (its error is
    argparse's one line)."""
    import argparse

    def parse(text: str) -> tuple[str, int]:
        try:
            return parse_address(text, what)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not HOST:PORT (a port in 0..65535)"
            ) from None

    parse.__name__ = what  # argparse names the type in its own messages
    return parse


def free_port(host: str = "127.0.0.1") -> int:
    """A UDP port on ``host`` that no socket holds now (the system's choice; for tests and
    the loopback harnesses, which bind it soon after)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def receiver_socket(
    address: str, port: int, interface: str = "0.0.0.0", recv_buffer_bytes: int = 1 << 20
) -> socket.socket:
    """A non-blocking UDP socket receiving on ``address:port``: a multicast group is joined
    on ``interface`` (the port shared with other listeners), any other address bound.

    Raises:
        OSError: the system refused (the socket is closed).
    """
    multicast = is_multicast(address)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if multicast and hasattr(socket, "SO_REUSEPORT"):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, recv_buffer_bytes)
        if multicast:
            sock.bind(("", port))
            mreq = struct.pack("=4s4s", socket.inet_aton(address), socket.inet_aton(interface))
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
        else:
            sock.bind((address, port))
        sock.setblocking(False)
    except OSError:
        sock.close()
        raise
    return sock


def sender_socket(
    address: str, ttl: int = 1, interface: str | None = None, blocking: bool = True
) -> socket.socket:
    """A UDP socket for sending to ``address``: for a multicast group with ``ttl``, loopback
    on (a receiver on the same machine hears it) and ``interface`` (None: the system's)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    if is_multicast(address):
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, ttl)
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        if interface is not None:
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(interface))
    sock.setblocking(blocking)
    return sock


class DatagramEnd:
    """One UDP socket held as ``_sock``: its descriptor for ``select``, closing, and use as
    a context manager (closed on leaving)."""

    _sock: socket.socket

    def fileno(self) -> int:
        """The socket's file descriptor (for ``select``)."""
        return self._sock.fileno()

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class DatagramSender(DatagramEnd):
    """Sends datagrams to one destination over UDP, counting them in ``sent``.

    A multicast destination gets the given TTL and multicast loopback (so a receiver on the
    same machine hears it).
    """

    def __init__(self, address: str, port: int, ttl: int = 1, interface: str | None = None) -> None:
        """Open the socket.

        Args:
            address: destination (multicast group or unicast address).
            port: destination port.
            ttl: multicast time-to-live.
            interface: local interface address for multicast (None: the system's choice).
        """
        self.destination = (address, port)
        self.sent = 0
        self._sock = sender_socket(address, ttl, interface)

    def send_bytes(self, data: bytes) -> int:
        """Send one raw datagram (any bytes; tests use this for garbage); the bytes sent."""
        n = self._sock.sendto(data, self.destination)
        self.sent += 1
        return n
