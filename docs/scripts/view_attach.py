"""Attach a reader to a live view until a run ends (docs/view.md's decision-time table).

    hexplan run 21_05.yaml -p tlppo -b 1000 -n 8 --seed 5 -t sim-realtime --json -q --view --view-port 8771 & \
        nice -n 5 python docs/scripts/view_attach.py http://127.0.0.1:8771/ $! browser

``browser``: Debian's headless chromium through Playwright, started before the run serves its page;
``stream``: a plain HTTP reader of the event stream. Prints what it received and its CPU seconds.
"""

from __future__ import annotations

import os
import resource
import sys
import time
import urllib.request

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run"]


def running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


def wait_for(url: str, seconds: float = 120.0) -> None:
    deadline = time.time() + seconds
    while time.time() < deadline:
        try:
            urllib.request.urlopen(url, timeout=1).read()
            return
        except OSError:
            time.sleep(0.05)
    raise SystemExit(f"{url}: nothing served in {seconds:.0f} s")


def main() -> None:
    url, pid, kind = sys.argv[1], int(sys.argv[2]), sys.argv[3] if len(sys.argv) > 3 else "browser"
    if kind == "stream":
        wait_for(url)
        t0, events = time.process_time(), 0
        with urllib.request.urlopen(url + "events", timeout=60) as response:
            for line in response:
                events += line.startswith(b"data: ")
                if b'"kind":"closed"' in line:
                    break
        print(f"stream: {events} events, {time.process_time() - t0:.2f} CPU-s")
        return
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=os.environ.get("HEXPLAN_CHROMIUM", "/usr/bin/chromium"), args=ARGS)
        page = browser.new_page()
        page.goto("about:blank")  # started before the run serves: it sees the run from its first step
        wait_for(url)
        page.goto(url)
        while running(pid):
            page.wait_for_timeout(500)
        status = page.inner_text("#live-status")
        browser.close()
    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(f"browser: {status}; browser and driver {used.ru_utime + used.ru_stime:.2f} CPU-s")


if __name__ == "__main__":
    main()
