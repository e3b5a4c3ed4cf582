"""A headless Chromium for the viewer's tests (tests/test_view.py, tests/test_view_live.py), via Playwright.

Debian's ``chromium`` (``apt-get install chromium``; ``.ci/run`` installs it) is driven through
Playwright's Python API with ``executable_path``: Playwright's own browser download is never used.
``HEXPLAN_CHROMIUM`` names another binary. Where neither the package nor Playwright can be had,
:func:`launch` skips the test with the reason; the test files hold tests that need no browser, so a
file is never skipped as a whole.

:class:`Watched` records what a page does that the tests forbid: console errors, uncaught exceptions,
and any request to somewhere other than the page's own file or server (every such request is aborted).
"""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import pytest

#: Chromium's flags for a sandboxed, silent, offline run (no background fetches of its own).
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


def chromium_path() -> str | None:
    path = os.environ.get("HEXPLAN_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    return path if path and Path(path).exists() else None


@contextmanager
def launch() -> Iterator[object]:
    """A Playwright Chromium browser (the test is skipped, with the reason, when there is none)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("needs a browser: Playwright is not installed (pip install -e '.[dev]')")
    path = chromium_path()
    if path is None:
        pytest.skip("needs a browser: no chromium binary (apt-get install chromium, or set HEXPLAN_CHROMIUM)")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=path, args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


@pytest.fixture(scope="module")
def browser():
    """One browser for a test module (launching one takes seconds)."""
    with launch() as b:
        yield b


@dataclass
class Watched:
    """A page and what it did that it should not have (see the module docstring)."""

    page: object
    errors: list[str] = field(default_factory=list)
    outside: list[str] = field(default_factory=list)

    def attribute(self, selector: str, name: str) -> str:
        return self.page.eval_on_selector(selector, f"e => e.getAttribute({name!r})")

    def text(self, selector: str) -> str:
        return self.page.inner_text(selector)

    def clean(self) -> None:
        """No console error, no exception, no request that left the machine."""
        assert not self.errors, self.errors
        assert not self.outside, f"requests outside the page's own origin: {self.outside}"


def open_page(browser, url: str, allowed: str, size: tuple[int, int] = (1280, 860)) -> Watched:
    """``url`` in a new page whose requests must start with ``allowed`` (others are aborted and recorded)."""
    page = browser.new_page(viewport={"width": size[0], "height": size[1]})
    watched = Watched(page)
    page.on("console", lambda m: watched.errors.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
    page.on("pageerror", lambda e: watched.errors.append(f"page error: {e}"))

    def route(r):
        if r.request.url.startswith(allowed):
            r.continue_()
        else:
            watched.outside.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto(url)
    page.wait_for_selector("#arena")
    return watched
