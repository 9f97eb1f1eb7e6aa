"""``cgvr studio``: serve the web studio on this machine.

The socket is bound here, before uvicorn starts, so a port in use is reported as a plain
``error: port 8000 is in use; pass --port ...`` instead of a server traceback.
"""

from __future__ import annotations

import argparse
import errno
import ipaddress
import os
import secrets
import socket
import sys
import threading
import time
import webbrowser

from cgvr.core.errors import InputError

DEFAULT_PORT = 8000


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``studio`` command to the ``cgvr`` command line."""
    parser = subparsers.add_parser(
        "studio",
        help="open the local web studio (a page per system) in your browser",
        description="Serve the cgvr studio on this machine and print its address.\n\n"
        "examples:\n  cgvr studio --open\n  cgvr studio --port 8123 --workers 4",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default: %(default)s); any other than loopback requires "
        "the access token printed at start (or $CGVR_STUDIO_TOKEN)",
    )
    parser.add_argument(
        "--port",
        type=int,
        default=DEFAULT_PORT,
        help="TCP port; 0 picks a free one (default: %(default)s)",
    )
    parser.add_argument("--open", action="store_true", help="open the studio in the web browser")
    parser.add_argument(
        "--workers",
        type=int,
        default=2,
        help="jobs that run at the same time (default: %(default)s)",
    )
    parser.set_defaults(handler=run_studio)


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening socket on (host, port), or an InputError saying what to do."""
    if not 0 <= port <= 65535:
        raise InputError(f"--port {port} is not a TCP port; use 1–65535 (or 0 for any free one)")
    try:
        family = socket.AF_INET6 if ipaddress.ip_address(host).version == 6 else socket.AF_INET
    except ValueError:
        family = socket.AF_INET  # a name such as localhost
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            raise InputError(
                f"port {port} is in use; pass --port {port + 1 if port else DEFAULT_PORT} "
                "(or another free port), or stop the program using it"
            ) from None
        if exc.errno in (errno.EACCES, errno.EPERM):
            raise InputError(
                f"not allowed to listen on port {port}; pass --port 8000 or above"
            ) from None
        raise InputError(f"cannot listen on {host}:{port} ({exc.strerror}); check --host") from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def run_studio(args: argparse.Namespace) -> int:
    """Serve until Ctrl+C."""
    import uvicorn

    from cgvr.studio.app import create_app

    if args.workers < 1:
        raise InputError(f"--workers {args.workers}: give at least 1")
    sock = bind_socket(args.host, args.port)
    port = sock.getsockname()[1]
    shown = f"[{args.host}]" if ":" in args.host else args.host
    url = f"http://{shown}:{port}/"
    loopback = args.host in {"127.0.0.1", "localhost", "::1"}
    token = None
    if not loopback:
        token = os.environ.get("CGVR_STUDIO_TOKEN") or secrets.token_urlsafe(24)
        url += f"?token={token}"
        print(
            f"note: listening on {args.host}: only browsers given the token (in the address "
            "below) can use the studio",
            file=sys.stderr,
        )
    app = create_app(workers=args.workers, allowed_hosts=[] if loopback else ["*"], token=token)
    # a live page's socket answers pings from the event loop: on a busy machine a late pong
    # is a slow studio, not a lost browser (uvicorn's default gives it 20 s)
    config = uvicorn.Config(
        app, log_level="warning", timeout_graceful_shutdown=3, ws_ping_timeout=60.0
    )
    server = uvicorn.Server(config)
    print(f"cgvr studio: serving at {url} (Ctrl+C stops it)", file=sys.stderr)
    if args.open:
        threading.Thread(target=_open_when_started, args=(server, url), daemon=True).start()
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:  # uvicorn re-raises Ctrl+C after its clean shutdown: the way out
        pass
    finally:
        sock.close()
    print("cgvr studio: stopped", file=sys.stderr)
    return 0


def _open_when_started(server: object, url: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not getattr(server, "started", False):
        if time.monotonic() > deadline:
            return
        time.sleep(0.05)
    webbrowser.open(url)


__all__ = ["bind_socket", "register", "run_studio"]
