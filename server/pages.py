"""The pages: the labeling page at ``/``, its static files at ``/static``, the API docs.

``/?token=...`` (the link ``winnow serve`` prints, or the sign-in form) trades a token for an
HTTP-only cookie; the page then talks to the REST API with that cookie. The static files hold
no secrets, so the sign-in form can use the same stylesheet.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Annotated

from fastapi import Depends, FastAPI, Query, Request, status
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles

from server.auth import COOKIE_NAME
from server.deps import get_principal, lookup

log = logging.getLogger(__name__)

FRONTEND = Path(__file__).resolve().parent.parent / "frontend"
COOKIE_MAX_AGE = 30 * 24 * 3600
# Without frontend/ beside the package (a non-editable install), the API still works.
FALLBACK_FORM = (
    "<p>Winnow: the page's files (frontend/) are not installed here. Sign in with a token, "
    'then use the REST API at <a href="/docs">/docs</a>.</p><!--message-->'
    '<form method="get" action="/"><label>Token <input name="token" type="password"></label>'
    '<button type="submit">Sign in</button></form>'
)


def find_frontend() -> Path:
    """``frontend/`` of the source tree (a non-editable install has none: see FALLBACK_FORM)."""
    if not (FRONTEND / "index.html").is_file():
        log.warning("no labeling page: %s has no index.html", FRONTEND)
    return FRONTEND


def add_pages(app: FastAPI, frontend: Path | None = None) -> None:
    """Mount ``frontend/`` at ``/static`` and add ``/``, ``/signout`` and the API docs."""
    frontend = frontend or find_frontend()
    signed_in = [Depends(get_principal)]
    if frontend.is_dir():
        app.mount("/static", StaticFiles(directory=frontend), name="static")

    def page(name: str) -> str | None:
        path = frontend / name
        return path.read_text() if path.is_file() else None

    def sign_in_form(message: str = "") -> HTMLResponse:
        html = (page("signin.html") or FALLBACK_FORM).replace("<!--message-->", message)
        return HTMLResponse(html, status_code=status.HTTP_401_UNAUTHORIZED)

    @app.get("/", include_in_schema=False)
    def root(
        request: Request, token: Annotated[str | None, Query(max_length=200)] = None
    ) -> Response:
        if token is not None:  # the printed link or the form: trade the token for a cookie
            token = token.strip()
            if lookup(request.app.state.reader, token) is None:
                return sign_in_form('<p class="error" role="alert">This token is not valid.</p>')
            response = RedirectResponse("/", status_code=status.HTTP_303_SEE_OTHER)
            response.set_cookie(
                COOKIE_NAME,
                token,
                httponly=True,
                samesite="strict",
                secure=request.app.state.settings.secure_cookie,
                max_age=COOKIE_MAX_AGE,
            )
            return response
        if lookup(request.app.state.reader, request.cookies.get(COOKIE_NAME)) is None:
            return sign_in_form()
        if not (frontend / "index.html").is_file():
            return HTMLResponse(FALLBACK_FORM.replace("<!--message-->", "<p>Signed in.</p>"))
        return FileResponse(frontend / "index.html", media_type="text/html")

    @app.post("/signout", include_in_schema=False)
    def signout() -> Response:
        response = RedirectResponse("/", status_code=status.HTTP_303_SEE_OTHER)
        response.delete_cookie(COOKIE_NAME, httponly=True, samesite="strict")
        return response

    @app.get("/openapi.json", include_in_schema=False, dependencies=signed_in)
    def openapi() -> JSONResponse:
        return JSONResponse(app.openapi())

    @app.get("/docs", include_in_schema=False, dependencies=signed_in)
    def docs() -> HTMLResponse:
        return get_swagger_ui_html(openapi_url="/openapi.json", title="Winnow API")
