"""A small WebSocket server end (RFC 6455) on asyncio streams, for the View module's page.

Python's standard library alone: the opening handshake (:func:`accept_key`,
:func:`handshake_response`), the framing (:func:`encode_frame`, :class:`FrameReader`) and a
connection (:class:`WebSocket`) with text messages, ping/pong and the close handshake.

What a server must do and this one does (RFC 6455 sec. 5): frames from the client must be
masked (an unmasked one closes the connection with 1002); control frames (close, ping,
pong) are at most 125 bytes and never fragmented; a fragmented message is a first frame of
opcode text or binary with FIN 0, then continuation frames, the last with FIN 1, and
control frames may come between the fragments; reserved bits set (no extension is
negotiated) and unknown opcodes close with 1002; a message over :data:`MAX_MESSAGE` bytes
closes with 1009; text that is not UTF-8 closes with 1007. The server's own frames are
never masked.

The server sends whole messages only (:meth:`WebSocket.send_text`) and never waits on a
slow client: :meth:`WebSocket.busy` says whether the transport still holds bytes of an
earlier message, and the View server then drops the frame instead of queueing it.
"""

from __future__ import annotations

import asyncio
import base64
import hashlib
import struct

__all__ = [
    "GUID",
    "MAX_MESSAGE",
    "OP_BINARY",
    "OP_CLOSE",
    "OP_CONT",
    "OP_PING",
    "OP_PONG",
    "OP_TEXT",
    "FrameReader",
    "ProtocolError",
    "WebSocket",
    "accept_key",
    "encode_frame",
    "handshake_response",
]

GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"
"""RFC 6455's magic string of the handshake."""
MAX_MESSAGE = 1 << 16
"""The largest message the server takes from a client (the page sends small commands)."""

OP_CONT, OP_TEXT, OP_BINARY = 0x0, 0x1, 0x2
OP_CLOSE, OP_PING, OP_PONG = 0x8, 0x9, 0xA
_DATA = (OP_TEXT, OP_BINARY)
_CONTROL = (OP_CLOSE, OP_PING, OP_PONG)


class ProtocolError(Exception):
    """A frame that breaks RFC 6455; ``code`` is the close code to answer with."""

    def __init__(self, message: str, code: int = 1002) -> None:
        super().__init__(message)
        self.code = code


def accept_key(key: str) -> str:
    """``Sec-WebSocket-Accept`` for a client's ``Sec-WebSocket-Key``."""
    digest = hashlib.sha1((key.strip() + GUID).encode("ascii")).digest()
    return base64.b64encode(digest).decode("ascii")


def handshake_response(headers: dict[str, str]) -> bytes:
    """The 101 answer to an upgrade request's headers (names lower case).

    Raises:
        ProtocolError: not a WebSocket upgrade (missing or wrong headers, version not 13).
    """
    if headers.get("upgrade", "").lower() != "websocket":
        raise ProtocolError("not a WebSocket upgrade (Upgrade header)")
    if "upgrade" not in headers.get("connection", "").lower():
        raise ProtocolError("not a WebSocket upgrade (Connection header)")
    if headers.get("sec-websocket-version", "") != "13":
        raise ProtocolError("unsupported Sec-WebSocket-Version (13 is)")
    key = headers.get("sec-websocket-key", "")
    try:
        if len(base64.b64decode(key, validate=True)) != 16:
            raise ValueError
    except ValueError:
        raise ProtocolError("bad Sec-WebSocket-Key") from None
    return (
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        f"Sec-WebSocket-Accept: {accept_key(key)}\r\n\r\n"
    ).encode("ascii")


def _mask(data: bytes, key: bytes) -> bytes:
    """``data`` XOR the repeated 4-byte ``key`` (masking and unmasking are the same)."""
    if not data:
        return b""
    n = len(data)
    k = int.from_bytes((key * (n // 4 + 1))[:n], "little")
    return (int.from_bytes(data, "little") ^ k).to_bytes(n, "little")


def encode_frame(opcode: int, payload: bytes, fin: bool = True, mask: bytes | None = None) -> bytes:
    """One frame; ``mask``: the 4-byte key (a client's frames), None for a server's."""
    head = bytearray([(0x80 if fin else 0) | opcode])
    bit = 0x80 if mask is not None else 0
    n = len(payload)
    if n < 126:
        head.append(bit | n)
    elif n < 1 << 16:
        head.append(bit | 126)
        head += struct.pack(">H", n)
    else:
        head.append(bit | 127)
        head += struct.pack(">Q", n)
    if mask is None:
        return bytes(head) + payload
    return bytes(head) + mask + _mask(payload, mask)


class FrameReader:
    """Reads frames from a stream and joins fragments into messages (module docstring).

    Args:
        require_mask: refuse unmasked frames (a server's reader: True).
        max_message: the largest message, bytes.
    """

    def __init__(self, require_mask: bool = True, max_message: int = MAX_MESSAGE) -> None:
        self.require_mask = require_mask
        self.max_message = max_message
        self._opcode: int | None = None  # of the message being fragmented
        self._parts: list[bytes] = []

    async def frame(self, reader: asyncio.StreamReader) -> tuple[bool, int, bytes]:
        """One frame: ``(fin, opcode, payload unmasked)``.

        Raises:
            ProtocolError: the frame breaks the protocol.
            asyncio.IncompleteReadError: the stream ended inside a frame.
        """
        b0, b1 = await reader.readexactly(2)
        fin, rsv, opcode = bool(b0 & 0x80), b0 & 0x70, b0 & 0x0F
        masked, n = bool(b1 & 0x80), b1 & 0x7F
        if rsv:
            raise ProtocolError("reserved bits set (no extension was negotiated)")
        if opcode not in (OP_CONT, *_DATA, *_CONTROL):
            raise ProtocolError(f"unknown opcode {opcode:#x}")
        if opcode in _CONTROL and (not fin or n > 125):
            raise ProtocolError("a control frame is fragmented or longer than 125 bytes")
        if self.require_mask and not masked:
            raise ProtocolError("a client's frame is not masked")
        if n == 126:
            (n,) = struct.unpack(">H", await reader.readexactly(2))
        elif n == 127:
            (n,) = struct.unpack(">Q", await reader.readexactly(8))
        if n > self.max_message:
            raise ProtocolError(f"a frame of {n} bytes (at most {self.max_message})", 1009)
        key = await reader.readexactly(4) if masked else None
        payload = await reader.readexactly(n) if n else b""
        if key is not None:
            payload = _mask(payload, key)
        return fin, opcode, payload

    async def message(self, reader: asyncio.StreamReader) -> tuple[int, bytes]:
        """The next message or control frame: ``(opcode, payload)``; a text message's
        payload is checked to be UTF-8."""
        while True:
            fin, opcode, payload = await self.frame(reader)
            if opcode in _CONTROL:
                return opcode, payload
            if opcode == OP_CONT:
                if self._opcode is None:
                    raise ProtocolError("a continuation frame without a message to continue")
            elif self._opcode is not None:
                raise ProtocolError("a new message inside a fragmented one")
            else:
                self._opcode = opcode
            self._parts.append(payload)
            if sum(map(len, self._parts)) > self.max_message:
                raise ProtocolError(f"a message over {self.max_message} bytes", 1009)
            if not fin:
                continue
            op, data = self._opcode, b"".join(self._parts)
            self._opcode, self._parts = None, []
            if op == OP_TEXT:
                try:
                    data.decode("utf-8")
                except UnicodeDecodeError:
                    raise ProtocolError("a text message that is not UTF-8", 1007) from None
            return op, data


class WebSocket:
    """One server-side connection after the handshake.

    Attributes:
        sent: messages sent; dropped: messages the owner chose not to send while
            :meth:`busy` (counted by the owner through :meth:`drop`).
        closed: whether the close handshake began or the stream ended.
        close_code: the code of the close frame received or sent (None before).
    """

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer
        self._frames = FrameReader(require_mask=True)
        self.sent = 0
        self.dropped = 0
        self.closed = False
        self.close_code: int | None = None

    def busy(self) -> bool:
        """Whether bytes of an earlier message still wait in the transport (a slow page)."""
        return self.writer.transport.get_write_buffer_size() > 0

    def drop(self) -> None:
        self.dropped += 1

    def send_text(self, text: str) -> None:
        """Write one text message without waiting (the transport buffers it)."""
        if self.closed or self.writer.is_closing():
            return
        self.writer.write(encode_frame(OP_TEXT, text.encode("utf-8")))
        self.sent += 1

    async def close(self, code: int = 1000, reason: str = "") -> None:
        """Send a close frame (once) and close the stream."""
        if not self.closed:
            self.closed = True
            self.close_code = code
            body = struct.pack(">H", code) + reason.encode("utf-8")[:123]
            try:
                self.writer.write(encode_frame(OP_CLOSE, body))
                await self.writer.drain()
            except (ConnectionError, RuntimeError):
                pass
        self.writer.close()

    async def messages(self):
        """Text messages from the client until it closes (answers pings, echoes the
        close); a protocol error closes the connection with its code."""
        try:
            while not self.closed:
                opcode, payload = await self._frames.message(self.reader)
                if opcode == OP_PING:
                    self.writer.write(encode_frame(OP_PONG, payload))
                elif opcode == OP_CLOSE:
                    code = struct.unpack(">H", payload[:2])[0] if len(payload) >= 2 else 1000
                    if len(payload) == 1:
                        raise ProtocolError("a close frame with a 1-byte body")
                    await self.close(code)
                elif opcode == OP_TEXT:
                    yield payload.decode("utf-8")
        except ProtocolError as exc:
            await self.close(exc.code, str(exc))
        except (asyncio.IncompleteReadError, ConnectionError):
            self.closed = True
            self.writer.close()
