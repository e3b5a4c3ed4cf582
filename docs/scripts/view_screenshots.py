"""Screenshots of a `hexplan view` page (docs/view.md's figures), in Debian's headless chromium via Playwright.

    python docs/scripts/view_screenshots.py replay.html docs/figures/view-replay.png --episode 0 --frame 9
    python docs/scripts/view_screenshots.py http://127.0.0.1:8765/ docs/figures/view-live.png --wait 12

A file is opened as a replay and shown at ``--episode``/``--frame`` (frame = step index; the page's
keys move there); a URL is a live page, shot ``--wait`` seconds after it opens (it follows the run).
"""

from __future__ import annotations

import argparse
from pathlib import Path

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("page", help="a replay .html file or a live view's URL")
    parser.add_argument("out", type=Path)
    parser.add_argument("--episode", type=int, default=0, help="position in the page's episode list")
    parser.add_argument("--frame", type=int, default=0)
    parser.add_argument("--wait", type=float, default=0.0, help="seconds to wait before the shot")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    a = parser.parse_args()
    from playwright.sync_api import sync_playwright

    url = a.page if "://" in a.page else Path(a.page).resolve().as_uri()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=a.chromium, args=ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 860})
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.goto(url)
        page.wait_for_selector("#arena")
        if a.episode:
            page.select_option("#episode", str(a.episode))
        if a.frame:
            page.eval_on_selector("#scrub", "(e, v) => { e.value = v; e.dispatchEvent(new Event('input')); }", a.frame)
        page.wait_for_timeout(int(a.wait * 1000) + 200)
        page.screenshot(path=str(a.out))
        browser.close()
    if errors:
        raise SystemExit(f"console errors: {errors}")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
