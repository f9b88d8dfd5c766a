"""``serve --workers N``: the server (with the player) as N processes on one port, run by
gunicorn with aiohttp's worker class (``aiohttp.GunicornWebWorker``), the standard way to run
an aiohttp application on several cores.

The port is chosen before the fork (port 0: a free one, which the ready line names). Where
the system has SO_REUSEPORT (Linux, the BSDs), every worker listens on that port with a
socket of its own and the kernel spreads new connections over them (gunicorn's
``reuse_port``): with one shared socket, the worker that wakes first accepts every waiting
connection, so a few keep-alive clients (a reverse proxy's upstream connections, a load
generator) would all land on one worker. Elsewhere the workers share gunicorn's one socket.
Each worker builds its own application after the fork (facecast.web.app.make_app in its
main thread), so the rules of facecast.adaptation.server on stylesheets and threads hold in
every process. The workers share what they adapt through the disk cache
(facecast.adaptation.variant_cache): the given ``cache_dir``, or else a temporary folder
shared by this server's workers and removed when it stops. Live items live in one worker:
the first to start owns them and the others relay to it through a folder of this server's
(facecast.adaptation.live.share, live_relay). The ready line is printed once:
when the master listens, or (own sockets) when the last of the first N workers does.
SIGINT (Ctrl-C) and SIGTERM stop the master, which stops its workers (each finishing its
requests within GRACE seconds).
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import socket
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from facecast.adaptation import server
from facecast.errors import FacecastError
from facecast.extras import require

if TYPE_CHECKING:
    from facecast.model.face_model import FaceModel

__all__ = ["GRACE", "serve_workers"]

#: Seconds a stopping worker has to finish its requests before it is killed.
GRACE = 30.0
#: Seconds a worker's event loop may go without a heartbeat before gunicorn restarts it.
_HEARTBEAT = 120


def _bind(host: str, port: int) -> str:
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def serve_workers(root: str | os.PathLike, host: str = "127.0.0.1", port: int = 8080, *,
                  workers: int = 2, on_ready: Callable[[str], None] | None = None,
                  face: FaceModel | None = None, cache_dir: str | os.PathLike | None = None,
                  header_timeout: float = server.KEEPALIVE, **limits) -> None:
    """Serve a content root with the player from ``workers`` processes until Ctrl-C (or
    SIGTERM); ``on_ready`` gets the URL once the port is bound. ``limits`` are
    facecast.web.app.make_app's keywords."""
    require("aiohttp.web")
    base = require("gunicorn.app.base")
    if not (isinstance(workers, int) and workers >= 1):
        raise FacecastError(f"workers must be 1 or more, not {workers!r}")
    server.check_limits(root, cache_dir=cache_dir, **limits)  # refuse here, not in each worker
    header_timeout = server.check_header_timeout(header_timeout)
    temporary = None
    if cache_dir is None:
        temporary = cache_dir = tempfile.mkdtemp(prefix="facecast-variants-")
    live_dir = tempfile.mkdtemp(prefix="facecast-live-")  # this server's workers' only
    holder = None
    try:
        if hasattr(socket, "SO_REUSEPORT"):
            holder = _hold_port(host, port)
            port = holder.getsockname()[1]
        _run(base.BaseApplication, Path(root), host, port, workers, on_ready, face,
             dict(limits, cache_dir=cache_dir), reuse_port=holder is not None,
             header_timeout=header_timeout, live_dir=live_dir)
    finally:
        shutil.rmtree(live_dir, ignore_errors=True)
        if holder is not None:
            holder.close()
        if temporary is not None:
            shutil.rmtree(temporary, ignore_errors=True)


def _hold_port(host: str, port: int) -> socket.socket:
    """A socket bound (not listening) to host:port with SO_REUSEPORT: it holds the port (port
    0: a free one) for the workers' own listening sockets."""
    try:
        info = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise FacecastError(f"cannot listen on {host}:{port} ({exc.strerror or exc})") from None
    family, kind, proto, _name, address = info[0]
    holder = socket.socket(family, kind, proto)
    try:
        holder.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        holder.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        holder.bind(address)
    except OSError as exc:
        holder.close()
        raise FacecastError(f"cannot listen on {host}:{port} ({exc.strerror or exc})") from None
    return holder


def _run(base_class: type, root: Path, host: str, port: int, workers: int,
         on_ready: Callable[[str], None] | None, face: FaceModel | None, limits: dict, *,
         reuse_port: bool, header_timeout: float, live_dir: str) -> None:
    async def build():
        """The worker's application and runner (in the worker, after the fork)."""
        from aiohttp import web

        from facecast.adaptation import live
        from facecast.web.app import make_app

        app = make_app(root, face=face, **limits)
        live.share(app, live_dir)  # one worker owns the live items, the others relay
        return web.AppRunner(app, handle_signals=False, keepalive_timeout=header_timeout,
                             shutdown_timeout=GRACE * 0.9)

    def when_ready(arbiter) -> None:
        """The master listens (one shared socket): ready."""
        if reuse_port or on_ready is None:
            return
        bound = port
        with contextlib.suppress(AttributeError, IndexError, OSError):
            bound = arbiter.LISTENERS[0].sock.getsockname()[1]
        on_ready(server.server_url(host, bound))

    def post_fork(arbiter, worker) -> None:
        """A worker listens on a socket of its own: ready once the first N all do (the
        ages of the workers gunicorn starts are 1..N, of later ones more)."""
        if reuse_port and on_ready is not None and worker.age == workers:
            on_ready(server.server_url(host, port))

    settings = {
        "bind": [_bind(host, port)],
        "workers": workers,
        "worker_class": "aiohttp.GunicornWebWorker",
        "timeout": _HEARTBEAT,
        "graceful_timeout": int(GRACE),
        "keepalive": max(1, round(header_timeout)),
        "proc_name": "facecast-serve",
        "when_ready": when_ready,
        "post_fork": post_fork,
        "control_socket_disable": True,  # gunicorn 24+: no control socket in $HOME
        "accesslog": None,
        "reuse_port": reuse_port,
        "loglevel": "info",
    }

    class Application(base_class):
        def load_config(self) -> None:  # noqa: D102
            for key, value in settings.items():
                if key in self.cfg.settings:
                    self.cfg.set(key, value)

        def load(self):  # noqa: D102
            return build

    master = os.getpid()
    try:
        Application().run()
    except SystemExit as exc:
        if os.getpid() != master:  # a worker ends here, on the master's stack it forked from:
            _worker_exit(exc.code)  # it must not go on as the master would
        if exc.code not in (0, None):
            raise FacecastError(f"the worker processes stopped with status {exc.code} "
                                "(see the log above)") from None


def _worker_exit(code: object) -> None:
    """End a worker process now, with its status (nothing of the master's cleanup runs)."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    logging.shutdown()
    os._exit(code if isinstance(code, int) else (0 if code is None else 1))
