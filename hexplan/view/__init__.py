"""See an episode: the replay page of an episode log (``hexplan view``) and the live view of a run (``--view``).

- :mod:`hexplan.view.data`: log records to page data (lenient: notes say what is missing);
- :mod:`hexplan.view.page`: the self-contained HTML page (assets in ``hexplan/view/assets/``);
- :mod:`hexplan.view.live`: the page served while a run plays, with server-sent events.

See docs/view.md.
"""

from __future__ import annotations

from pathlib import Path

from hexplan.view.data import PageData, read_log
from hexplan.view.live import LiveView
from hexplan.view.page import page_html

__all__ = ["LiveView", "PageData", "page_html", "read_log", "write_replay"]


def write_replay(log: str | Path, out: str | Path, episodes: list[int] | None = None) -> PageData:
    """Write the replay page of ``log`` (only ``episodes`` when given) to ``out``; its page data.

    Raises :class:`hexplan.errors.InputError` for a file that is not a log and :class:`hexplan.HexplanError`
    when ``out`` cannot be written; what the log lacks is in the returned data's ``notes``.
    """
    from hexplan.errors import HexplanError
    from hexplan.io import open_for_writing

    page = read_log(log, episodes)
    html = page_html(page.to_dict())
    try:
        with open_for_writing(out) as f:
            f.write(html)
    except OSError as exc:
        raise HexplanError(f"{out}: cannot write: {exc.strerror or exc}") from None
    return page
