"""The error answers every route can give, written into the OpenAPI schema from the routes
themselves, so that the schema promises exactly what clients can get (the fuzz test holds the
app to it); and a 422 that survives any input."""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from typing import Any

from fastapi import FastAPI, Request, status
from fastapi.dependencies.models import Dependant
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from pydantic import BaseModel, Field

from server.deps import get_admin, get_principal


class ErrorBody(BaseModel):
    """What a refused request gets: a sentence saying what is wrong."""

    detail: str = Field(examples=["no run with id 7"])


def _error(description: str) -> dict[str, Any]:
    return {"model": ErrorBody, "description": description}


def _calls(dependant: Dependant) -> Iterator[Any]:
    for sub in dependant.dependencies:
        yield sub.call
        yield from _calls(sub)


def api_routes(routes: Iterable[Any]) -> Iterator[APIRoute]:
    """Every API route, walking into included routers."""
    for route in routes:
        if hasattr(route, "original_router"):  # FastAPI's record of an include_router
            yield from api_routes(route.original_router.routes)
        elif isinstance(route, APIRoute):
            yield route


def document_errors(app: FastAPI) -> None:
    """Add 400, 401, 403, 404 and 413 to each route's responses, where the route can give them.

    400: a body that is not JSON. 401: a route behind a token. 403: a route for admins. 404: a
    route with an id in its path (unknown, or not yours). 413: a body over the size limit.
    """
    for route in api_routes(app.routes):
        if not route.include_in_schema:
            continue
        calls = set(_calls(route.dependant))
        extra: dict[int, dict[str, Any]] = {}
        if route.body_field is not None:
            extra[400] = _error("The body is not valid JSON")
            extra[413] = _error("The body is over the size limit")
        if get_principal in calls or get_admin in calls:
            extra[401] = _error("No valid token")
        if get_admin in calls:
            extra[403] = _error("The token is not an admin's")
        if route.dependant.path_params:
            extra[404] = _error("No such object, or not one of your runs")
        for code, response in extra.items():
            route.responses.setdefault(code, response)


def _printable(value: Any, limit: int = 200) -> Any:
    """An echoed input that JSON can carry: NaN and Inf as strings, long inputs cut short."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, str | bytes) and len(value) > limit:
        return f"{value[:limit]!r}... ({len(value)} long)"
    if isinstance(value, dict):
        return {k: _printable(v, limit) for k, v in list(value.items())[:20]}
    if isinstance(value, list | tuple):
        shown = [_printable(v, limit) for v in value[:20]]
        return [*shown, f"... ({len(value)} items)"] if len(value) > 20 else shown
    return value


async def validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    """FastAPI's 422, except that it never fails on the input it echoes (a NaN made a 500)."""
    errors = [
        {k: _printable(v) if k == "input" else v for k, v in error.items() if k != "ctx"}
        | ({"ctx": _printable(error["ctx"])} if "ctx" in error else {})
        for error in exc.errors()
    ]
    return JSONResponse(
        {"detail": jsonable_encoder(errors)}, status_code=status.HTTP_422_UNPROCESSABLE_CONTENT
    )
