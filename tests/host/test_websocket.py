"""host.websocket: RFC 6455 framing edge cases over a real loopback TCP connection."""

from __future__ import annotations

import asyncio
import os
import struct

import pytest

from host.websocket import (
    OP_BINARY,
    OP_CLOSE,
    OP_CONT,
    OP_PING,
    OP_PONG,
    OP_TEXT,
    FrameReader,
    ProtocolError,
    WebSocket,
    accept_key,
    encode_frame,
    handshake_response,
)


def test_accept_key_is_rfc_6455s_example():
    assert accept_key("dGhlIHNhbXBsZSBub25jZQ==") == "s3pPLMBiTxaQ9kYGzzhZRbK+xOo="


def test_handshake_refuses_what_is_not_an_upgrade():
    good = {"upgrade": "websocket", "connection": "keep-alive, Upgrade",
            "sec-websocket-version": "13",
            "sec-websocket-key": "dGhlIHNhbXBsZSBub25jZQ=="}  # fmt: skip
    assert b"s3pPLMBiTxaQ9kYGzzhZRbK+xOo=" in handshake_response(good)
    for key, bad in (("upgrade", "h2c"), ("sec-websocket-version", "8"),
                     ("sec-websocket-key", "short"), ("connection", "close")):  # fmt: skip
        with pytest.raises(ProtocolError):
            handshake_response(dict(good, **{key: bad}))


def _reader(data: bytes) -> asyncio.StreamReader:
    r = asyncio.StreamReader()
    r.feed_data(data)
    r.feed_eof()
    return r


def _read(data: bytes, **kw):
    async def go():
        return await FrameReader(**kw).message(_reader(data))

    return asyncio.run(go())


def _masked(opcode: int, payload: bytes, fin: bool = True) -> bytes:
    return encode_frame(opcode, payload, fin=fin, mask=os.urandom(4))


@pytest.mark.parametrize("size", [0, 1, 125, 126, 65535, 65536])
def test_masked_frames_of_every_length_form(size):
    payload = os.urandom(size)
    assert _read(_masked(OP_BINARY, payload), max_message=1 << 17) == (OP_BINARY, payload)
    head = encode_frame(OP_BINARY, payload)[:2]
    assert head[1] == (size if size < 126 else 126 if size < 65536 else 127)


def test_fragments_join_with_a_ping_between():
    data = (_masked(OP_TEXT, "hé".encode()[:2], fin=False) + _masked(OP_PING, b"p")
            + _masked(OP_CONT, "hé".encode()[2:] + b"llo", fin=True))  # fmt: skip

    async def go():
        r, fr = _reader(data), FrameReader()
        return [await fr.message(r), await fr.message(r)]

    assert asyncio.run(go()) == [(OP_PING, b"p"), (OP_TEXT, "héllo".encode())]


@pytest.mark.parametrize(
    "data, code",
    [
        (encode_frame(OP_TEXT, b"unmasked"), 1002),
        (bytes([0xC1, 0x80]) + b"\0" * 4, 1002),  # RSV1 set
        (bytes([0x83, 0x80]) + b"\0" * 4, 1002),  # opcode 3 is reserved
        (encode_frame(OP_PING, b"x", fin=False, mask=b"abcd"), 1002),
        (encode_frame(OP_PING, b"x" * 126, mask=b"abcd"), 1002),
        (encode_frame(OP_CONT, b"x", mask=b"abcd"), 1002),
        (encode_frame(OP_TEXT, b"a", fin=False, mask=b"abcd")
         + encode_frame(OP_TEXT, b"b", mask=b"abcd"), 1002),
        (encode_frame(OP_TEXT, b"\xff\xfe", mask=b"abcd"), 1007),
        (encode_frame(OP_BINARY, b"x" * 70000, mask=b"abcd"), 1009),
    ],
    ids=["unmasked", "rsv", "opcode", "fragmented-ping", "long-ping", "lone-continuation",
         "interleaved", "not-utf8", "too-long"],
)  # fmt: skip
def test_protocol_errors_carry_their_close_code(data, code):
    with pytest.raises(ProtocolError) as info:
        _read(data)
    assert info.value.code == code


def test_a_connection_answers_ping_echoes_close_and_yields_text():
    """A real server connection on 127.0.0.1: text in, a ping answered with its pong, the
    client's close answered with the same code."""

    async def go():
        got: list[str] = []

        async def handle(reader, writer):
            ws = WebSocket(reader, writer)
            async for text in ws.messages():
                got.append(text)
                ws.send_text(text.upper())

        server = await asyncio.start_server(handle, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        client = FrameReader(require_mask=False)
        writer.write(_masked(OP_TEXT, b"halt"))
        echo = await client.frame(reader)
        writer.write(_masked(OP_PING, b"42"))
        pong = await client.frame(reader)
        writer.write(_masked(OP_CLOSE, struct.pack(">H", 1000) + b"bye"))
        close = await client.frame(reader)
        rest = await reader.read()
        writer.close()
        server.close()
        await server.wait_closed()
        return got, echo, pong, close, rest

    got, echo, pong, close, rest = asyncio.run(go())
    assert got == ["halt"]
    assert echo == (True, OP_TEXT, b"HALT")
    assert pong == (True, OP_PONG, b"42")
    assert close[1] == OP_CLOSE and struct.unpack(">H", close[2][:2])[0] == 1000
    assert rest == b""  # the server closed the stream after its close frame


def test_a_protocol_error_closes_with_1002():
    async def go():
        async def handle(reader, writer):
            async for _ in WebSocket(reader, writer).messages():
                pass

        server = await asyncio.start_server(handle, "127.0.0.1", 0)
        reader, writer = await asyncio.open_connection(
            "127.0.0.1", server.sockets[0].getsockname()[1]
        )
        writer.write(encode_frame(OP_TEXT, b"no mask"))
        frame = await FrameReader(require_mask=False).frame(reader)
        writer.close()
        server.close()
        return frame

    fin, op, body = asyncio.run(go())
    assert op == OP_CLOSE and struct.unpack(">H", body[:2])[0] == 1002
