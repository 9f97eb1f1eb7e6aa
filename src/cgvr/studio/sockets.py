"""What the studio's live pages (websockets) share: the same-origin check and how a session
ends on an error: ``{"error": message}`` is sent, then the socket is closed with 1008 (the
client's input: a :class:`~cgvr.core.errors.CgvrError`) or 1011 (our fault: logged with its
traceback, the client told only where to look).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import AsyncIterator
from urllib.parse import urlsplit

from fastapi import WebSocket, WebSocketDisconnect

from cgvr.core.errors import CgvrError

log = logging.getLogger("cgvr.studio")


def same_origin(ws: WebSocket) -> bool:
    """True when the socket was opened by a page of this studio (or by a non-browser client,
    which sends no Origin): a browser lets any site open a websocket to localhost."""
    origin = ws.headers.get("origin")
    return origin is None or urlsplit(origin).netloc == ws.headers.get("host", "")


async def close_with(ws: WebSocket, message: str, code: int) -> None:
    """Send ``{"error": message}`` and close with ``code``; a client already gone is fine."""
    try:
        await ws.send_text(json.dumps({"error": message}))
        await ws.close(code=code)
    except (RuntimeError, WebSocketDisconnect, asyncio.CancelledError):
        pass


@contextlib.asynccontextmanager
async def socket_errors(ws: WebSocket, *, failed: str, internal: str) -> AsyncIterator[None]:
    """Run a live session's body: the client leaving ends it quietly; a ``CgvrError`` is sent
    to the client and closes with 1008; any other exception is logged as ``"cgvr studio:
    {failed}"`` and the client gets ``internal`` (what to say instead of the details), 1011."""
    try:
        yield
    except WebSocketDisconnect:
        return
    except CgvrError as exc:
        await close_with(ws, str(exc), 1008)
    except Exception:
        log.exception("cgvr studio: %s", failed)
        await close_with(ws, internal, 1011)
