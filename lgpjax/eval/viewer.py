"""``DIR/index.html``: an interactive page of every run of an evaluation (``lgpjax view DIR``).

One self-contained HTML file: the page's markup, script and style
(``lgpjax/resources/viewer/``: plain JavaScript drawing SVG, no library) and the runs of
``DIR/segments.jsonl`` (:func:`lgpjax.eval.viewer_data.page_data`) are embedded; the
page's content security policy allows no request, so it works from ``file://`` and
fetches nothing. It shows a sortable, filterable table of the runs; a chosen run is drawn
from above beside the other modes' runs of its segment, on one 10 Hz time slider.
"""

from __future__ import annotations

import http.server
import json
from collections.abc import Iterable, Sequence
from importlib import resources
from pathlib import Path

from lgpjax.eval.viewer_data import SEGMENTS_FILE, ViewerError, page_data, read_results
from lgpjax.fileio import atomic_write_text, check_output_path

VIEW_FILE = "index.html"
DATA_ELEMENT_ID = "lgpjax-data"

# ---------------------------------------------------------------------------------------------- the page

def embed_json(data) -> str:
    """``data`` as JSON that is safe inside a ``<script>`` element.

    ``<``, ``>`` and ``&`` are written as ``\\u003c``, ``\\u003e``, ``\\u0026`` (so no
    ``</script>`` or ``<!--`` can end or change the element), and U+2028 / U+2029 as
    escapes; ``JSON.parse`` gives back the same values.
    """
    text = json.dumps(data, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    for raw, escaped in (("<", "\\u003c"), (">", "\\u003e"), ("&", "\\u0026"), ("\u2028", "\\u2028"),
                         ("\u2029", "\\u2029")):
        text = text.replace(raw, escaped)
    return text


def embedded_data(page: str) -> dict:
    """The data a page written by :func:`render_page` embeds (the inverse of :func:`embed_json`)."""
    start_tag = f'<script type="application/json" id="{DATA_ELEMENT_ID}">'
    start = page.index(start_tag) + len(start_tag)
    return json.loads(page[start: page.index("</script>", start)])


def _asset(name: str) -> str:
    return resources.files("lgpjax").joinpath("resources", "viewer", name).read_text(encoding="utf-8")


def _escape_html(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def render_page(records: Sequence[dict], title: str) -> str:
    """The whole page: markup, style, script and the runs' data (:func:`page_data`) in one string."""
    data = embed_json(page_data(records, title))
    script = _asset("viewer.js")
    if "</script" in script.lower():
        raise AssertionError("viewer.js must not contain '</script'")
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; style-src 'unsafe-inline'; "
        "script-src 'unsafe-inline'; img-src data:\">\n"
        f"<title>{_escape_html(title)}</title>\n<style>\n{_asset('viewer.css')}\n</style>\n</head>\n"
        f"<body>\n{_asset('viewer.html')}\n"
        f"<script type=\"application/json\" id=\"{DATA_ELEMENT_ID}\">{data}</script>\n"
        f"<script>\n{script}\n</script>\n</body>\n</html>\n"
    )


def write_view(directory: str | Path, records: Iterable[dict] | None = None) -> Path:
    """Write ``directory/index.html`` from ``records`` (default: ``directory/segments.jsonl``); returns its path."""
    directory = Path(directory)
    records = read_results(directory) if records is None else list(records)
    path = directory / VIEW_FILE
    check_output_path(path, inputs=[directory / SEGMENTS_FILE], kind="file", flag="DIR")
    title = f"lgpjax evaluation: {directory.resolve().name} ({len(records)} runs)"
    atomic_write_text(path, render_page(records, title))
    return path


def page_server(path: Path, port: int = 8000) -> http.server.ThreadingHTTPServer:
    """An HTTP server on ``127.0.0.1:port`` (only this machine can connect) that answers the page ``path`` at
    ``/`` and ``/<its name>`` and 404 to anything else; ``port`` 0 takes a free one."""
    body = path.read_bytes()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 - the base class's name
            if self.path.split("?")[0] not in ("/", f"/{path.name}"):
                self.send_error(404)
                return
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, format, *args):  # noqa: A002 - the base class's name
            pass

    try:
        return http.server.ThreadingHTTPServer(("127.0.0.1", port), Handler)
    except OSError as error:
        raise ViewerError(f"--port {port}: cannot listen on 127.0.0.1 ({error.strerror})") from None


def serve(path: Path, port: int = 8000, log=print) -> None:
    """Serve the page ``path`` (:func:`page_server`) until interrupted."""
    with page_server(path, port) as server:
        log(f"serving http://127.0.0.1:{server.server_address[1]}/{path.name} (Ctrl-C stops)")
        server.serve_forever()
