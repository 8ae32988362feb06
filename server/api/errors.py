"""The API's 422 answers: FastAPI's detail list (JSON-safe) plus a one-line ``message`` for people,
and the same shape for config errors and range checks raised by the handlers."""

from __future__ import annotations

import math
from typing import Any

from fastapi import HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from snakecpg.learning.config import ConfigError


def finite_or_str(value: Any) -> Any:
    """JSON-safe copy of a validation error's fields (NaN/inf inputs become strings)."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: finite_or_str(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_str(v) for v in value]
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    return str(value)


async def validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    """422 with FastAPI's detail list (made JSON-safe: a NaN input is echoed as "nan") and a one-line
    ``message`` for people."""
    errors = [finite_or_str(dict(e)) for e in exc.errors()]
    for e in errors:
        e.pop("url", None)
    parts = []
    for e in errors:
        loc = ".".join(str(p) for p in e.get("loc", []) if p != "body") or "body"
        parts.append(f"{loc}: {e.get('msg')}")
    return JSONResponse({"detail": errors, "message": "; ".join(parts)}, status_code=422)


def config_error_detail(exc: ConfigError) -> list[dict[str, Any]]:
    """A ConfigError as a FastAPI-style 422 detail: one entry per problem, ``loc`` the field's path."""
    out = []
    for path, message in exc.errors:
        loc = ["body", *path.replace("[", ".").replace("]", "").split(".")] if path else ["body"]
        out.append({"loc": loc, "msg": f"{path}: {message}" if path else message, "type": "config_error"})
    return out


def unprocessable(loc: list[str], msg: str, kind: str = "value", **extra: Any) -> HTTPException:
    """A 422 naming one input (``loc``, as FastAPI's own: ``["query", "runs"]``)."""
    return HTTPException(422, [{"loc": loc, "msg": msg, "type": kind, **extra}])
