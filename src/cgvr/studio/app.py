"""The studio's FastAPI application: the shell every system's page plugs into.

``create_app()`` discovers the pages (:mod:`cgvr.studio.registry`), mounts each at
``/<slug>/`` with its API under ``/api/<slug>/`` and its static files under
``/static/<slug>/``, and adds what every page shares: the job routes (``/api/jobs/...``),
uploads with a body limit, the front-end kit (``/static/kit/``) and one error format:
every failure is JSON ``{"error": "<what is wrong and what to do>"}``.

All HTML is generated here with no inline script or style, and is sent with a strict
Content-Security-Policy, so pages keep every script in a ``.js`` file and every style in a
``.css`` file.
"""

from __future__ import annotations

import contextlib
import hmac
import html
import logging
import mimetypes
from collections.abc import AsyncIterator, Iterable
from http.cookies import CookieError, SimpleCookie
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp, Message, Receive, Scope, Send

import cgvr
from cgvr.core.errors import CgvrError
from cgvr.core.io import DEFAULT_MAX_BYTES
from cgvr.studio import jobs as jobs_module
from cgvr.studio.jobs import MEDIA_TYPES, JobManager, internal_error_message
from cgvr.studio.registry import StudioPage, discover_pages, sort_pages
from cgvr.studio.uploads import MULTIPART_SLACK, BodyLimitMiddleware, UploadStore

log = logging.getLogger("cgvr.studio")

STATIC = Path(__file__).parent / "static"
KIT = STATIC / "kit"

#: Everything same-origin; no inline script or style, no eval, no framing, no plugins.
CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
    "media-src 'self' blob:; connect-src 'self'; worker-src 'self' blob:; font-src 'self'; "
    "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
)
#: Seconds a client told "busy" (503) or "too many jobs" (429) should wait before retrying.
RETRY_AFTER = "2"
#: Hosts the studio answers to (a DNS-rebinding page on another name is refused).
DEFAULT_HOSTS = frozenset({"127.0.0.1", "localhost", "::1", "testserver"})

for _ext, _type in MEDIA_TYPES.items():
    mimetypes.add_type(_type, _ext)


def create_app(
    *,
    max_upload_bytes: int = DEFAULT_MAX_BYTES,
    workers: int = 2,
    pages: Iterable[StudioPage] | None = None,
    max_queued: int = 16,
    allowed_hosts: Iterable[str] | None = None,
    token: str | None = None,
    disconnect_grace: float = 10.0,
) -> FastAPI:
    """Build the studio app.

    ``pages`` defaults to the discovered ones (tests pass their own); ``max_upload_bytes``
    bounds one uploaded file (the request body may be :data:`MULTIPART_SLACK` larger);
    ``workers`` and ``max_queued`` size the job pool; ``allowed_hosts`` adds host names the
    server may be reached by (``"*"`` for any); ``token`` (what ``cgvr studio --host`` beyond
    loopback generates) is then required by every route and websocket.
    """
    page_list = sort_pages(list(discover_pages() if pages is None else pages))
    slugs = [p.slug for p in page_list]
    for page in page_list:
        page.check()
        if slugs.count(page.slug) > 1:
            raise ValueError(f"two pages have the slug {page.slug!r}")
    jobs = JobManager(workers=workers, max_queued=max_queued, disconnect_grace=disconnect_grace)
    uploads = UploadStore(jobs.root / "uploads", max_bytes=max_upload_bytes)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        jobs.open()
        uploads.open()
        yield
        jobs.shutdown()

    app = FastAPI(
        title="cgvr studio",
        version=cgvr.__version__,
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
        openapi_url="/api/openapi.json",
    )
    app.state.jobs = jobs
    app.state.uploads = uploads
    app.state.pages = page_list
    app.state.max_upload_bytes = max_upload_bytes
    #: what links handed to another device (the kiosk's QR codes) must carry; None on loopback
    app.state.access_token = token or None

    app.add_middleware(BodyLimitMiddleware, max_body=max_upload_bytes + MULTIPART_SLACK)
    app.add_middleware(GuardMiddleware, hosts=DEFAULT_HOSTS | set(allowed_hosts or ()), token=token)
    _add_error_handlers(app)

    @app.get("/api/health")
    def health() -> dict[str, Any]:
        """Liveness and the limits a page should know before uploading."""
        return {
            "ok": True,
            "version": cgvr.__version__,
            "max_upload_bytes": max_upload_bytes,
            "workers": workers,
        }

    @app.get("/api/pages")
    def list_pages() -> list[dict[str, Any]]:
        """The registered pages, in index order."""
        return [
            {"slug": p.slug, "title": p.title, "summary": p.summary, "url": f"/{p.slug}/"}
            for p in page_list
        ]

    app.include_router(jobs_module.router)

    @app.get("/", response_class=HTMLResponse)
    def index() -> HTMLResponse:
        return HTMLResponse(render_index(page_list))

    @app.get("/favicon.ico", include_in_schema=False)
    def favicon() -> FileResponse:
        return FileResponse(KIT / "favicon.svg", media_type="image/svg+xml")

    app.mount("/static/kit", StaticFiles(directory=KIT), name="kit")
    for page in page_list:
        _mount_page(app, page)
    return app


def _mount_page(app: FastAPI, page: StudioPage) -> None:
    app.include_router(page.router, prefix=f"/api/{page.slug}")
    if page.static_dir is not None:
        app.mount(f"/static/{page.slug}", StaticFiles(directory=page.static_dir), name=page.slug)

    def page_view() -> HTMLResponse:
        return HTMLResponse(render_page(page))

    app.add_api_route(
        f"/{page.slug}/",
        page_view,
        methods=["GET"],
        response_class=HTMLResponse,
        include_in_schema=False,
        name=f"page-{page.slug}",
    )


# -- HTML ----------------------------------------------------------------------------------


def render_shell(
    title: str,
    main_html: str,
    *,
    scripts: Iterable[str] = (),
    styles: Iterable[str] = (),
    heading: str | None = None,
) -> str:
    """The page frame every studio page shares: header with home link, one main column."""
    esc = html.escape
    links = "".join(
        f'\n  <link rel="stylesheet" href="{esc(s)}">' for s in ["/static/kit/kit.css", *styles]
    )
    mods = "".join(f'\n  <script type="module" src="{esc(s)}"></script>' for s in scripts)
    crumb = f'<span class="kit-crumb">{esc(heading)}</span>' if heading else ""
    return f"""<!doctype html>
<html lang="en">
<head>
  <meta charset="utf-8">
  <meta name="viewport" content="width=device-width, initial-scale=1">
  <meta name="color-scheme" content="light dark">
  <title>{esc(title)}</title>
  <link rel="icon" href="/static/kit/favicon.svg" type="image/svg+xml">{links}{mods}
</head>
<body>
  <a class="kit-skip" href="#main">Skip to content</a>
  <header class="kit-header">
    <a class="kit-home" href="/" aria-label="cgvr studio home">cgvr <span>studio</span></a>
    {crumb}
  </header>
  <main id="main" class="kit-main">
{main_html}
  </main>
</body>
</html>
"""


def render_index(pages: list[StudioPage]) -> str:
    """The index: one card per working page."""
    esc = html.escape
    cards = "\n".join(
        f'    <li class="kit-card"><a href="/{esc(p.slug)}/"><h2>{esc(p.title)}</h2>'
        f"<p>{esc(p.summary)}</p></a></li>"
        for p in pages
    )
    if not pages:
        cards = '    <li class="kit-card kit-empty"><p>No pages are available.</p></li>'
    main = (
        "    <h1>cgvr studio</h1>\n"
        '    <p class="kit-lead">Ten published graphics, animation and VR systems, '
        "running on your machine. Pick one.</p>\n"
        f'    <ul class="kit-cards" id="pages">\n{cards}\n    </ul>'
    )
    return render_shell("cgvr studio", main)


def render_page(page: StudioPage) -> str:
    """A page: title, summary, the shared error box, ``body.html`` and ``page.js``/``page.css``."""
    esc = html.escape
    body = ""
    scripts: list[str] = []
    styles: list[str] = []
    if page.static_dir is not None:
        d = Path(page.static_dir)
        if (d / "body.html").is_file():
            body = (d / "body.html").read_text(encoding="utf-8")
        if (d / "page.js").is_file():
            scripts.append(f"/static/{page.slug}/page.js")
        if (d / "page.css").is_file():
            styles.append(f"/static/{page.slug}/page.css")
    main = (
        f"    <h1>{esc(page.title)}</h1>\n"
        f'    <p class="kit-lead">{esc(page.summary)}</p>\n'
        '    <div id="kit-error" class="kit-error" role="alert" hidden></div>\n'
        f'    <div id="app" data-slug="{esc(page.slug)}">\n{body}\n    </div>'
    )
    return render_shell(
        f"{page.title} · cgvr studio", main, scripts=scripts, styles=styles, heading=page.title
    )


# -- errors --------------------------------------------------------------------------------

_SOURCES = {
    "body": "field",
    "query": "query parameter",
    "path": "path part",
    "header": "header",
}


def validation_message(exc: RequestValidationError) -> str:
    """One readable sentence for FastAPI's validation errors."""
    parts = []
    for err in exc.errors():
        loc = [str(x) for x in err.get("loc", ())]
        source = _SOURCES.get(loc[0], loc[0]) if loc else "request"
        name = ".".join(loc[1:]) or source
        if err.get("type") == "missing":
            parts.append(f"the {source} '{name}' is missing")
        else:
            parts.append(f"the {source} '{name}' is invalid: {err.get('msg', 'bad value')}")
    return "invalid request: " + ("; ".join(parts) or "the request could not be read")


def _wants_html(request: Request) -> bool:
    return not request.url.path.startswith("/api/") and "text/html" in request.headers.get(
        "accept", ""
    )


def _add_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(CgvrError)
    async def cgvr_error(request: Request, exc: CgvrError) -> JSONResponse:
        message = request.app.state.jobs.scrub(str(exc))
        # "busy" (queue full, 503) and "too many of yours" (429) are worth retrying shortly
        headers = {"Retry-After": RETRY_AFTER} if exc.http_status in (429, 503) else None
        return JSONResponse({"error": message}, status_code=exc.http_status, headers=headers)

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse(
            {"error": validation_message(exc), "details": jsonable_errors(exc)}, status_code=422
        )

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException) -> Response:
        if exc.status_code == 404:
            message = f"nothing at {request.url.path}; the studio's pages are listed at /"
            if _wants_html(request):
                main = (
                    "    <h1>Not found</h1>\n"
                    f'    <p class="kit-lead">{html.escape(message)}</p>\n'
                    '    <p><a class="kit-button" href="/">Back to the studio</a></p>'
                )
                return HTMLResponse(render_shell("Not found · cgvr studio", main), 404)
        elif exc.status_code == 405:
            message = f"{request.method} is not allowed on {request.url.path}"
        else:
            message = str(exc.detail)
        return JSONResponse(
            {"error": message}, status_code=exc.status_code, headers=getattr(exc, "headers", None)
        )


def jsonable_errors(exc: RequestValidationError) -> list[dict[str, Any]]:
    """FastAPI's error list without the raw input (it may be a whole upload)."""
    return [
        {
            "loc": [str(x) for x in e.get("loc", ())],
            "msg": str(e.get("msg", "")),
            "type": e.get("type"),
        }
        for e in exc.errors()
    ]


TOKEN_COOKIE = "cgvr_token"
NEED_TOKEN = (
    "this studio needs its access token: open the address `cgvr studio` printed when it started "
    "(it ends in ?token=…)"
)


class GuardMiddleware:
    """Host, cross-site and token checks, security headers, and the 500 for our own bugs.

    * a request whose ``Host`` is not ours (DNS rebinding) gets 400; a state-changing request
      or a websocket from another origin (a web page talking to localhost) gets 403;
    * with a ``token`` (a studio listening beyond loopback, as Jupyter does) every request and
      websocket must carry it: ``?token=`` once (it is then kept in an HttpOnly, SameSite=Strict
      cookie for that port), the cookie, or ``Authorization: token …``; else 401;
    * every response gets the CSP and ``nosniff``; static files are revalidated each time;
    * an unexpected exception is logged with its traceback and answered
      ``500 {"error": "internal error: ..."}`` without the traceback.
    """

    def __init__(self, app: ASGIApp, hosts: Iterable[str], token: str | None = None) -> None:
        self.app = app
        self.hosts = frozenset(hosts)
        self.token = token or None

    def _token_given(self, scope: Scope, headers: dict[str, str]) -> tuple[bool, bool]:
        """(the request carries the token, it came in the query: set the cookie)."""
        if self.token is None:
            return True, False
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        for value in query.get("token", []):
            if hmac.compare_digest(value.encode(), self.token.encode()):
                return True, True
        auth = headers.get("authorization", "")
        scheme, _, value = auth.partition(" ")
        if scheme.lower() in {"token", "bearer"} and hmac.compare_digest(
            value.strip().encode(), self.token.encode()
        ):
            return True, False
        try:
            jar = SimpleCookie(headers.get("cookie", ""))
        except CookieError:
            return False, False
        morsel = jar.get(_cookie_name(headers.get("host", "")))
        if morsel is not None and hmac.compare_digest(morsel.value.encode(), self.token.encode()):
            return True, False
        return False, False

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1"): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host", "")
        websocket = scope["type"] == "websocket"
        refuse = _refuse_websocket if websocket else _json
        if "*" not in self.hosts and _hostname(host) not in self.hosts:
            await refuse(send, 400, f"unknown host {host!r}; open the studio at http://127.0.0.1")
            return
        origin = headers.get("origin")
        unsafe = websocket or scope["method"] not in {"GET", "HEAD", "OPTIONS"}
        if unsafe and origin and origin != "null" and urlsplit(origin).netloc != host:
            await refuse(send, 403, "cross-site request refused; use the studio's own pages")
            return
        authorized, set_cookie = self._token_given(scope, headers)
        if not authorized:
            await refuse(send, 401, NEED_TOKEN)
            return
        client = scope.get("client")
        jobs_module.CLIENT.set(client[0] if client else None)
        if websocket:
            await self.app(scope, receive, send)
            return
        static = scope["path"].startswith("/static/")
        started = False
        cookie = (
            f"{_cookie_name(host)}={self.token}; HttpOnly; SameSite=Strict; Path=/"
            if set_cookie
            else None
        )

        async def send_with_headers(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                extra = [
                    (b"content-security-policy", CSP.encode()),
                    (b"x-content-type-options", b"nosniff"),
                    (b"referrer-policy", b"no-referrer"),
                ]
                if static:
                    extra.append((b"cache-control", b"no-cache"))
                if cookie:
                    extra.append((b"set-cookie", cookie.encode("latin-1")))
                message = {**message, "headers": [*message.get("headers", []), *extra]}
            await send(message)

        try:
            await self.app(scope, receive, send_with_headers)
        except Exception as exc:
            message, ref = internal_error_message(exc)
            log.error(
                "cgvr studio: %s %s failed [ref %s]",
                scope["method"],
                scope["path"],
                ref,
                exc_info=exc,
            )
            if started:
                raise
            await _json(send, 500, message)


def _cookie_name(host: str) -> str:
    """One cookie a port: two studios on one machine keep their own tokens."""
    port = host.rsplit(":", 1)[1] if host.count(":") == 1 else ""
    return f"{TOKEN_COOKIE}_{port}" if port.isdigit() else TOKEN_COOKIE


async def _refuse_websocket(send: Send, status: int, message: str) -> None:
    """Refuse a websocket upgrade: the server answers the handshake with 403 (ASGI has no
    other status for it), and the reason goes to the log."""
    log.warning("cgvr studio: websocket refused (%d): %s", status, message)
    await send({"type": "websocket.close", "code": 1008, "reason": message[:120]})


def _hostname(host: str) -> str:
    if host.startswith("["):
        return host[1:].split("]", 1)[0]
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


async def _json(send: Send, status: int, message: str) -> None:
    import json

    body = json.dumps({"error": message}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                (b"content-security-policy", CSP.encode()),
                (b"x-content-type-options", b"nosniff"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


__all__ = ["CSP", "GuardMiddleware", "create_app", "render_index", "render_page", "render_shell"]
