"""The live view (``hexplan run --view``, :class:`hexplan.view.LiveView`): the page and its event stream.

The tests marked "browser" need headless Chromium (tests/view_browser.py) and are skipped, with the
reason, only where it cannot be had; the others talk HTTP with the standard library.
"""

from __future__ import annotations

import io
import json
import socket
import textwrap
import threading
import urllib.request

import pytest

from hexplan.agent import Session
from hexplan.cli.app import main
from hexplan.view import LiveView

from view_browser import browser, open_page  # noqa: F401  (browser: a fixture)


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """The records of two short episodes of TLPPO (header, steps, ends), as the agent writes them."""
    arena = tmp_path_factory.mktemp("live") / "arena.yaml"
    arena.write_text(textwrap.dedent("""
        name: live-test
        layout: {radius: 5}
        obstacles: [20, 21, 30, 31, 45, 46, 60, 61]
    """))
    out = io.StringIO()
    with Session(str(arena), "tlppo", 100) as session:
        session.play(4, [0, 1], out)
    return arena, [json.loads(line) for line in out.getvalue().splitlines()]


def stream(url: str, events: list[dict], done: threading.Event) -> None:
    """Read the server-sent events at ``url`` into ``events`` until ``closed``."""
    with urllib.request.urlopen(url, timeout=10) as response:
        for raw in response:
            line = raw.decode("utf-8").rstrip("\n")
            if line.startswith("data: "):
                events.append(json.loads(line[6:]))
                if events[-1]["kind"] == "closed":
                    break
    done.set()


def test_the_page_and_every_record_as_it_comes(logged):
    _, records = logged
    with LiveView(port=0) as view:
        assert view.url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(view.url, timeout=10) as response:
            html = response.read().decode("utf-8")
        assert "connect-src 'self'" in html and '"live":true' in html
        half = len(records) // 2
        for r in records[:half]:  # a browser that connects late gets everything so far first
            view.publish(r)
        events: list[dict] = []
        done = threading.Event()
        reader = threading.Thread(target=stream, args=(view.url + "events", events, done), daemon=True)
        reader.start()
        for _ in range(500):  # connected: the backlog has started to arrive
            if events:
                break
            threading.Event().wait(0.02)
        for r in records[half:]:
            view.publish(r)
    assert done.wait(10)
    kinds = [e["kind"] for e in events]
    assert kinds[0] == "run" and kinds[-1] == "closed"
    steps = [e["step"] for e in events if e["kind"] == "step"]
    logged_steps = [r for r in records if r["type"] == "step"]
    assert [(s["prey"], s["predator"], s["decision"]) for s in steps] == [(r["prey"], r["predator"], r["decision"]) for r in logged_steps]
    assert [e["end"]["outcome"] for e in events if e["kind"] == "end"] == [r["outcome"] for r in records if r["type"] == "end"]


def test_a_long_run_keeps_only_its_last_episodes(logged):
    _, records = logged
    header, rest = records[0], records[1:]
    with LiveView(port=0, keep=1) as view:
        view.publish(header)
        for episode in range(3):
            for r in rest:
                view.publish({**r, "episode": episode})
        kept = {e[1] for e in view._events}
    assert kept == {None, 2}  # the run header (and notes), and the last episode


def test_a_port_in_use_is_an_input_error(logged, capsys):
    arena, _ = logged
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["run", str(arena), "-p", "shortest-path", "-n", "1", "-q", "--view", "--view-port", str(port)]) == 2
    err = capsys.readouterr().err
    assert f"cannot serve on 127.0.0.1:{port}" in err and "Traceback" not in err


def test_run_with_view_serves_while_it_plays(logged, tmp_path, capsys):
    arena, _ = logged
    log = tmp_path / "run.jsonl"
    assert main(["run", str(arena), "-p", "shortest-path", "-n", "2", "-q", "--view", "--view-port", "0", "--log", str(log)]) == 0
    err = capsys.readouterr().err
    assert "live view: http://127.0.0.1:" in err
    assert sum('"type":"end"' in line for line in log.read_text().splitlines()) == 2  # the log is written as before


def test_browser_live_page_follows_the_run(browser, logged, tmp_path):  # noqa: F811
    """Browser: the live page draws each step as it is published, stops following when scrubbed back,
    follows again when asked, and says when the run has closed; nothing leaves the machine; no console error."""
    _, records = logged
    steps = [r for r in records if r["type"] == "step" and r["episode"] == 0]
    with LiveView(port=0) as view:
        w = open_page(browser, view.url, view.url)
        page = w.page
        try:
            view.publish(records[0])
            prey = "() => document.getElementById('prey').getAttribute('data-cell')"
            for k in range(4):
                view.publish(steps[k])
                page.wait_for_function(f"() => ({prey})() === '{steps[k]['prey']}'")
                assert f"step {steps[k]['step']} " in w.text("#step-label")
            assert "live" in w.text("#live-status")
            page.keyboard.press("Home")  # scrubbed back: new steps do not move the view
            view.publish(steps[4])
            page.wait_for_function("() => document.getElementById('scrub').max === '4'")
            assert page.eval_on_selector("#scrub", "e => e.value") == "0" and not page.is_checked("#follow")
            page.check("#follow")
            page.wait_for_function(f"() => ({prey})() === '{steps[4]['prey']}'")
            page.screenshot(path=str(tmp_path / "live.png"))
            view.close()
            page.wait_for_function("() => document.getElementById('live-status').textContent.includes('closed')")
            w.clean()
        finally:
            page.close()
    assert (tmp_path / "live.png").stat().st_size > 10_000


def test_a_failing_view_never_stops_the_run(logged, monkeypatch):
    _, records = logged
    with LiveView(port=0) as view:
        view.publish(records[0])

        def broken(record, where=""):
            raise KeyError("boom")

        monkeypatch.setattr(view._page, "add", broken)
        view.publish(records[1])  # no exception reaches the agent
        view.publish(records[2])
        assert view.error == "KeyError: 'boom'"
        notes = [json.loads(e[2]) for e in view._events if b'"note"' in e[2]]
    assert notes == [{"kind": "note", "text": "the live view stopped: KeyError: 'boom'"}]
