"""A loopback HTTP endpoint the page calls to ask the server under test for a new frame.

``GET /push?k=K`` runs ``push(K)`` in the benchmark process and answers JSON
``{"server_s": seconds}`` (with ``Access-Control-Allow-Origin: *``, since the page is served
from another port).  The page times from just before its ``fetch`` to the first repaint.
"""
from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlparse

__all__ = ["SideChannel"]


class SideChannel:
    """Serve ``/push?k=K`` on 127.0.0.1:``port`` (0: any free port) in a daemon thread."""

    def __init__(self, push, port=0):
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):                 # noqa: N802 - http.server's name
                q = parse_qs(urlparse(self.path).query)
                try:
                    body = {"server_s": outer.push(int(q.get("k", ["0"])[0]))}
                    code = 200
                except Exception as exc:      # noqa: BLE001 - reported to the page
                    body, code = {"error": f"{type(exc).__name__}: {exc}"}, 500
                data = json.dumps(body).encode()
                self.send_response(code)
                self.send_header("Content-Type", "application/json")
                self.send_header("Access-Control-Allow-Origin", "*")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def log_message(self, *args):
                pass

        self.push = push
        self.httpd = ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self.port = self.httpd.server_address[1]
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def trigger_js(self, k):
        """The page-side request for frame ``k`` (an async function body)."""
        return f"await fetch('http://127.0.0.1:{self.port}/push?k={int(k)}');"

    def close(self):
        self.httpd.shutdown()
        self.httpd.server_close()
