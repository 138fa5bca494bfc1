"""Serve the explorer: a Bokeh server on 127.0.0.1 (``host`` to change), one :class:`~.app.ExplorerApp` per page."""

from __future__ import annotations

import logging
import sys
import threading
import webbrowser

log = logging.getLogger("linkwear.explore")


def free_port(host: str, port: int) -> int:
    """``port``, or for 0 a free port on ``host`` (bound and released: the server binds it right after)."""
    from bokeh.server.util import bind_sockets

    from ..errors import InvalidInputError

    try:
        sockets, actual = bind_sockets(host, port)
    except OSError as exc:
        raise InvalidInputError(f"The '--port' option: cannot listen on {host} port {port} ({exc.strerror}).") from None
    for sock in sockets:
        sock.close()
    return int(actual)


def make_document(subject, start, *, front=None, baseline=None):
    """The Bokeh session handler: a page for ``start`` (or for the design its URL's query string gives)."""
    from .app import ExplorerApp

    def handler(doc):
        context = getattr(doc, "session_context", None)
        request = getattr(context, "request", None) if context is not None else None
        query = dict(getattr(request, "arguments", None) or {})
        try:
            ExplorerApp(subject, start, front=front, baseline=baseline, query=query).attach(doc)
        except Exception as exc:  # a page that says why, and one line in the log: never a traceback
            from bokeh.models import Div

            log.error("linkwear explore: the page failed: %s: %s", exc.__class__.__name__, exc)
            doc.add_root(Div(text=f"linkwear explore could not build the page: {exc.__class__.__name__}: {exc}"))

    return handler


def _warm(subject):
    try:
        if subject.warm_fast():
            print("linkwear explore: the fast path is compiled; views now use it", file=sys.stderr, flush=True)
    except Exception as exc:  # the dense path goes on serving
        log.warning("linkwear explore: the fast path is not used (%s: %s)", exc.__class__.__name__, exc)


def serve(subject, start, *, front=None, baseline=None, host="127.0.0.1", port=0, open_browser=True, warm=True) -> int:
    """Serve until interrupted; prints the page's address (with the starting design's query) first. ``warm``:
    compile the fast path in a background thread and use it once it agrees with the dense path."""
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server

    from .model import to_query

    port = free_port(host, port)
    origins = [f"{host}:{port}"] + ([f"localhost:{port}"] if host in ("127.0.0.1", "localhost") else [])
    if host in ("0.0.0.0", "::", ""):  # every address of this machine: pages from any of them may connect
        origins = [f"*:{port}"]
    app = Application(FunctionHandler(make_document(subject, start, front=front, baseline=baseline)))
    server = Server({"/": app}, address=host, port=port, allow_websocket_origin=origins, num_procs=1)
    server.start()
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{port}/?{to_query(subject, start)}"
    print(f"linkwear explore: serving {url} (Ctrl+C stops)", flush=True)
    if warm:  # the dense path first (no compile before the first view); the fast path once compiled
        threading.Thread(target=_warm, args=(subject,), daemon=True).start()
    if open_browser:
        server.io_loop.add_callback(lambda: webbrowser.open(url))
    try:
        server.io_loop.start()
    except KeyboardInterrupt:
        print("linkwear explore: stopped", file=sys.stderr)
    finally:
        server.stop()
    return 0
