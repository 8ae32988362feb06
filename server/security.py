"""Request guards for the REST API, as one small ASGI middleware.

* **Body size**: a request body over ``max_body_bytes`` gets 413, declared (Content-Length) or
  streamed.
* **Token**: with a token configured, every state-changing request (any method but GET, HEAD and
  OPTIONS) needs ``Authorization: Bearer <token>``; 401 otherwise, before the body is even read,
  so nothing changes. The token is compared in constant time and never logged. Paths under
  ``token_exempt_prefixes`` (a browser's own timeline view, which changes nothing shared) need none.
* **Host and Origin** (cross-site requests and DNS rebinding against a server on 127.0.0.1): with
  ``allowed_hosts`` set, a request whose Host header names another host gets 400; a state-changing
  request from a page of another origin (its Origin header differs from its Host) gets 403.
"""

from __future__ import annotations

import hmac
import json
from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Message, Receive, Scope, Send

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


def _host_name(host_header: str) -> str:
    """The host part of a Host header value: ``[::1]:8000`` -> ``::1``, ``Example:80`` -> ``example``."""
    host = host_header.strip().lower()
    if host.startswith("["):
        return host[1 : host.find("]")] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


async def _send_json(send: Send, status: int, detail: str, extra_headers: Iterable[tuple[bytes, bytes]] = ()):
    body = json.dumps({"detail": detail}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    headers.extend(extra_headers)
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


class GuardMiddleware:
    """See the module docstring."""

    def __init__(
        self,
        app: ASGIApp,
        token: str | None = None,
        token_exempt_prefixes: Iterable[str] = (),
        max_body_bytes: int = 64 * 1024,
        allowed_hosts: Iterable[str] | None = None,
    ) -> None:
        self.app = app
        self._token = token.encode() if token else None
        self.token_exempt_prefixes = tuple(token_exempt_prefixes)
        self.max_body_bytes = max_body_bytes
        self.allowed_hosts = {h.lower() for h in allowed_hosts} if allowed_hosts is not None else None

    def __repr__(self) -> str:  # never show the token
        return f"GuardMiddleware(token={'set' if self._token else 'none'}, max_body={self.max_body_bytes})"

    def _authorized(self, headers: Headers) -> bool:
        if self._token is None:
            return True
        value = headers.get("authorization", "")
        scheme, _, credentials = value.partition(" ")
        if scheme.lower() != "bearer":
            return False
        return hmac.compare_digest(credentials.strip().encode(), self._token)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        host = headers.get("host", "")
        if self.allowed_hosts is not None and _host_name(host) not in self.allowed_hosts:
            await _send_json(send, 400, "unexpected Host header")
            return
        method = scope["method"].upper()
        if method not in SAFE_METHODS:
            origin = headers.get("origin")
            if origin is not None and origin != "null":
                if urlsplit(origin).netloc.lower() != host.lower():
                    await _send_json(send, 403, "cross-origin request refused")
                    return
            elif origin == "null":
                await _send_json(send, 403, "cross-origin request refused")
                return
            exempt = any(scope.get("path", "").startswith(p) for p in self.token_exempt_prefixes)
            if not exempt and not self._authorized(headers):
                await _send_json(
                    send,
                    401,
                    "this server needs 'Authorization: Bearer <token>' to change anything",
                    [(b"www-authenticate", b'Bearer realm="snakecpg"')],
                )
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
