"""Request guards for the REST API that must act before any handler, as one small ASGI middleware.

* **Body size**: a request body over ``max_body_bytes`` gets 413, declared (Content-Length) or
  streamed.
* **Origin** (cross-site requests against a server on 127.0.0.1): a state-changing request (any
  method but GET, HEAD and OPTIONS) from a page of another origin (its Origin header differs from its
  Host, or is ``null``) gets 403.

The Host header is checked by Starlette's TrustedHostMiddleware (DNS rebinding: a foreign Host gets
400) and the bearer token by a router dependency (:func:`snakecpg.server.api.deps.require_token`), both
wired in :func:`snakecpg.server.app.create_app`.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Message, Receive, Scope, Send

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


async def _send_json(send: Send, status: int, detail: str, extra_headers: Iterable[tuple[bytes, bytes]] = ()):
    body = json.dumps({"detail": detail}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    headers.extend(extra_headers)
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


class GuardMiddleware:
    """See the module docstring."""

    def __init__(self, app: ASGIApp, max_body_bytes: int = 64 * 1024) -> None:
        self.app = app
        self.max_body_bytes = max_body_bytes

    def __repr__(self) -> str:
        return f"GuardMiddleware(max_body={self.max_body_bytes})"

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        if scope["method"].upper() not in SAFE_METHODS:
            origin = headers.get("origin")
            if origin == "null" or (
                origin is not None and urlsplit(origin).netloc.lower() != headers.get("host", "").lower()
            ):
                await _send_json(send, 403, "cross-origin request refused")
                return
        length = headers.get("content-length")
        if length is not None:
            try:
                too_large = int(length) > self.max_body_bytes
            except ValueError:
                await _send_json(send, 400, "bad Content-Length")
                return
            if too_large:
                await _send_json(send, 413, f"request body over {self.max_body_bytes} bytes")
                return

        received = 0
        started = False
        refused = False

        async def limited_receive() -> Message:
            nonlocal received, refused
            if refused:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_body_bytes:
                    # Answer 413 now and make the app see a gone client (FastAPI turns any error
                    # raised while reading the body into a 400, so raising here would not do).
                    refused = True
                    if not started:
                        await _send_json(send, 413, f"request body over {self.max_body_bytes} bytes")
                    return {"type": "http.disconnect"}
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if refused:
                return  # the 413 has been sent; whatever the app answers is dropped
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        await self.app(scope, limited_receive, guarded_send)
