"""The viewer's page: one self-contained HTML file from the package's assets and the page data.

``assets/view.html`` is the skeleton, ``view.css`` and ``view.js`` are inlined into it and the page data
(:mod:`hexplan.view.data`) is embedded as a JSON script element, so the file opens from a disk or an
e-mail attachment with nothing to fetch. Its Content-Security-Policy lets the page run only its own
inline script and style (by their hashes) and fetch nothing; a live page may also connect to the
server that sent it, for its event stream.
"""

from __future__ import annotations

import base64
import hashlib
import json
from functools import lru_cache
from importlib import resources
from typing import Any


@lru_cache(maxsize=None)
def asset(name: str) -> str:
    """The text of ``hexplan/view/assets/<name>`` (package data)."""
    return resources.files("hexplan.view").joinpath("assets", name).read_text(encoding="utf-8")


def _digest(text: str) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode("utf-8")).digest()).decode("ascii") + "'"


def embed_json(value: Any) -> str:
    """``value`` as JSON that cannot end the script element holding it (``<`` written as ``\\u003c``)."""
    return json.dumps(value, separators=(",", ":"), ensure_ascii=False).replace("<", "\\u003c").replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")


def page_html(data: dict[str, Any]) -> str:
    """The page for page data ``data`` (:meth:`hexplan.view.data.PageData.to_dict`); live when ``data["live"]``."""
    script, style = asset("view.js"), asset("view.css")
    connect = "'self'" if data.get("live") else "'none'"
    csp = f"default-src 'none'; script-src {_digest(script)}; style-src {_digest(style)}; img-src 'none'; connect-src {connect}"
    html = asset("view.html")
    # each marker once, in this order; the data last, so that nothing in it is taken for a marker
    for marker, value in (("__CSP__", csp), ("__STYLE__", style), ("__SCRIPT__", script)):
        head, sep, tail = html.partition(marker)
        html = head + value + tail
    head, _, tail = html.partition("__DATA__")
    return head + embed_json(data) + tail
