"""cgvr.studio.sockets: the live pages' same-origin check and how a session ends on an error
(1008 with the message for bad input, 1011 with no details for our faults, logged)."""

from __future__ import annotations

import json
import logging

import pytest
from fastapi import FastAPI, WebSocket, WebSocketDisconnect
from fastapi.testclient import TestClient

from cgvr.core.errors import InputError
from cgvr.studio.sockets import same_origin, socket_errors


@pytest.fixture
def client() -> TestClient:
    app = FastAPI()

    @app.websocket("/ws")
    async def session(ws: WebSocket) -> None:
        if not same_origin(ws):
            await ws.close(code=1008)
            return
        await ws.accept()
        async with socket_errors(ws, failed="test session failed", internal="internal error"):
            while True:
                msg = await ws.receive_text()
                if msg == "bad":
                    raise InputError("that is bad input; send 'ok'")
                if msg == "bug":
                    raise RuntimeError("secret detail")
                await ws.send_text(f"echo {msg}")

    return TestClient(app)


def _closed_with(ws) -> int:  # type: ignore[no-untyped-def]
    with pytest.raises(WebSocketDisconnect) as info:
        ws.receive_text()
    return info.value.code


def test_bad_input_is_told_and_closes_1008(client: TestClient) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.send_text("hi")
        assert ws.receive_text() == "echo hi"
        ws.send_text("bad")
        assert json.loads(ws.receive_text()) == {"error": "that is bad input; send 'ok'"}
        assert _closed_with(ws) == 1008


def test_our_fault_is_logged_not_shown_and_closes_1011(
    client: TestClient, caplog: pytest.LogCaptureFixture
) -> None:
    with (
        caplog.at_level(logging.ERROR, logger="cgvr.studio"),
        client.websocket_connect("/ws") as ws,
    ):
        ws.send_text("bug")
        assert json.loads(ws.receive_text()) == {"error": "internal error"}
        assert _closed_with(ws) == 1011
    [record] = [r for r in caplog.records if r.name == "cgvr.studio"]
    assert record.getMessage() == "cgvr studio: test session failed"
    assert record.exc_info and "secret detail" in str(record.exc_info[1])


def test_the_client_leaving_ends_the_session_quietly(
    client: TestClient, caplog: pytest.LogCaptureFixture
) -> None:
    with (
        caplog.at_level(logging.ERROR, logger="cgvr.studio"),
        client.websocket_connect("/ws") as ws,
    ):
        ws.send_text("hi")
        assert ws.receive_text() == "echo hi"
    assert not [r for r in caplog.records if r.name == "cgvr.studio"]


def test_another_sites_page_is_refused(client: TestClient) -> None:
    evil = {"origin": "http://evil.example"}
    with pytest.raises(WebSocketDisconnect) as info, client.websocket_connect("/ws", headers=evil):
        pass
    assert info.value.code == 1008
    with client.websocket_connect("/ws", headers={"origin": "http://testserver"}) as ws:
        ws.send_text("x")
        assert ws.receive_text() == "echo x"
