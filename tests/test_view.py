"""``hexplan view``: the step log's belief and options, the page data, and the replay page in a real browser.

The tests marked "browser" load pages in headless Chromium (tests/view_browser.py) and are skipped,
with the reason, only where it cannot be had; the others need none, so this file never skips whole.
"""

from __future__ import annotations

import io
import json
import textwrap

import numpy as np
import pytest

from hexplan.agent import HEAT_LEVELS, LOG_OPTIONS, belief_heat, decode_heat, run_episodes
from hexplan.cli.app import main
from hexplan.view import read_log, write_replay

from view_browser import browser, open_page  # noqa: F401  (browser: a fixture)

ARENA = """
    name: view-test
    layout: {radius: 5}
    obstacles: [20, 21, 30, 31, 45, 46, 60, 61]
"""


@pytest.fixture(scope="module")
def arena(tmp_path_factory):
    path = tmp_path_factory.mktemp("view") / "arena.yaml"
    path.write_text(textwrap.dedent(ARENA))
    return path


@pytest.fixture(scope="module")
def tlppo_log(arena):
    path = arena.parent / "tlppo.jsonl"
    assert main(["run", str(arena), "-p", "tlppo", "-b", "200", "-n", "3", "--seed", "3", "-q", "--log", str(path)]) == 0
    return path


def records(path, kind="step"):
    return [r for r in map(json.loads, path.read_text().splitlines()) if r.get("type") == kind]


# -- the log: belief and options ---------------------------------------------------------------------

def test_heat_keeps_every_cell_with_mass_to_within_a_level():
    rng = np.random.default_rng(0)
    p = rng.random(91) ** 4
    p[[3, 50, 90]] = 0.0
    p[7] = 1e-9  # a trace of mass: never drawn as empty
    p /= p.sum()
    heat = belief_heat(p)
    back = decode_heat(heat, 91)
    assert len(heat["levels"]) == 91 - 1  # the zero at the end is left out
    assert np.all((back > 0) == (p > 0))
    assert np.max(np.abs(back - p)) <= heat["max"] / HEAT_LEVELS + 1e-9
    assert heat["levels"][int(np.argmax(p))] == "_"  # the top level
    assert belief_heat(np.zeros(5)) == {"max": 0.0, "levels": ""}


@pytest.mark.parametrize("planner, overrides", [("tlppo", []), ("pomcp", []), ("tlppo", [("plugins.tlppo.profile", "lab-2022")])],
                         ids=["tlppo", "pomcp", "tlppo-lab-2022"])
def test_planners_report_options_only_when_a_log_asks(arena, planner, overrides):
    from hexplan import Budget, Observation
    from hexplan.agent import Session

    with Session(str(arena), planner, 200, overrides=overrides) as session:
        params = session.planner.params
        # a decision's options count its own branches and those kept from the one before (TLPPO's reuse:
        # at most reuse_cap of them, and each option's share rounded up by at most one)
        kept = params.reuse_cap if getattr(params, "reuse", 0) > 0 and params.search == "hexplan" else 0
        plain = session.play(5, [0])
        log = io.StringIO()
        logged = session.play(5, [0], log)
        again = session.play(5, [0])
        # after a run without a log, a decision reports nothing again
        rng = np.random.default_rng(0)
        obs = Observation(step=0, prey=int(session.problem.world.start))
        session.belief.reset(obs, rng)
        session.planner.reset(rng)
        assert session.planner.decide(obs, session.belief, Budget(branches=50), rng).options == ()
        session.planner.report_options(3)
        assert 0 < len(session.planner.decide(obs, session.belief, Budget(branches=50), rng).options) <= 3
    # asking changes nothing the planner decides
    assert [r["steps"] for r in plain] == [r["steps"] for r in logged] == [r["steps"] for r in again]
    steps = [json.loads(line) for line in log.getvalue().splitlines() if '"type":"step"' in line]
    searched = [s for s in steps if s["branches"] > 0]
    assert searched and all(s.get("options") for s in searched)
    for s in searched:
        options = s["options"]
        assert len(options) <= LOG_OPTIONS
        visits = [o[2] for o in options]
        chosen = s.get("info", {}).get("option", s["decision"])
        assert chosen in [o[0] for o in options]  # the chosen option is always listed
        assert all(o[1] == s["decision"] for o in options if o[0] == chosen)
        ranked = [o[2] for o in options if o[0] != chosen]
        assert ranked == sorted(ranked, reverse=True)
        assert sum(visits) <= s["branches"] + (kept + len(visits) if kept and s["step"] > 0 else 0)
        assert s["belief"]["heat"]["levels"]


def test_a_planner_without_report_options_still_logs(arena):
    log = io.StringIO()
    run_episodes(str(arena), "shortest-path", 10, seed=1, log=log)
    steps = [json.loads(line) for line in log.getvalue().splitlines() if '"type":"step"' in line]
    assert steps and not any("options" in s for s in steps)


# -- page data -------------------------------------------------------------------------------------

def test_page_data_follows_the_log(tlppo_log):
    page = read_log(tlppo_log).to_dict()
    logged = records(tlppo_log)
    assert page["notes"] == []
    assert [e["index"] for e in page["episodes"]] == [0, 1, 2]
    steps = [s for e in page["episodes"] for s in e["steps"]]
    assert len(steps) == len(logged)
    for s, r in zip(steps, logged):
        assert (s["step"], s["prey"], s["predator"], s["seen"], s["decision"]) == (r["step"], r["prey"], r["predator"], r["seen"] >= 0, r["decision"])
        assert s["option"] == r.get("info", {}).get("option", r["decision"])
        assert s["heat"] == r["belief"]["heat"]["levels"] and s["options"] == r["options"]
    assert [e["end"]["outcome"] for e in page["episodes"]] == [r["outcome"] for r in records(tlppo_log, "end")]
    assert read_log(tlppo_log, [1]).to_dict()["episodes"][0]["index"] == 1


def test_page_size_bound_for_a_150_step_episode(tmp_path):
    """docs/view.md's bound: a 150-step episode of the lab's 331-cell arena, every belief spread, fits in 200 KB."""
    header = {"type": "run", "version": 1, "planner": "tlppo", "budget": {"branches": 1000},
              "arena": {"name": "a", "radius": 10, "spacing": 0.11, "start": 0, "goal": 330, "obstacles": list(range(40, 76)),
                        "lppo": list(range(100, 135))}}
    rng = np.random.default_rng(1)
    lines = [header]
    for t in range(150):
        p = rng.random(331)
        belief = {"particles": 1000, "entropy": 7.9, "map": 5, "p_map": 0.01, "top": [[c, 0.003] for c in range(24)], "heat": belief_heat(p)}
        options = [[100 + k, 1, 900 - k, -3.123456] for k in range(LOG_OPTIONS)]
        lines.append({"type": "step", "episode": 0, "step": t, "prey": t, "predator": 300, "seen": -1, "decision": t + 1, "ms": 12.345,
                      "update_ms": 0.1, "branches": 1000, "belief": belief, "options": options,
                      "info": {"option": 100, "visits": 900, "value": -3.1, "nodes": 800}})
    lines.append({"type": "end", "episode": 0, "outcome": "goal", "steps": 150, "prey": 330, "predator": 300})
    log = tmp_path / "long.jsonl"
    log.write_text("".join(json.dumps(r) + "\n" for r in lines))
    out = tmp_path / "long.html"
    write_replay(log, out)
    assert out.stat().st_size < 200 * 1024


@pytest.mark.parametrize("case, note", [
    ("truncated", "cut short"),
    ("version", "log version 9"),
    ("no-belief", "no belief in the log"),
    ("top-only", "only its most probable cells"),
    ("no-end", "no end record for episode 0"),
])
def test_what_a_log_lacks_is_noted_and_the_page_still_written(tlppo_log, tmp_path, capsys, case, note):
    bad = bad_log(tlppo_log, tmp_path, case)
    out = tmp_path / "bad.html"
    assert main(["view", str(bad), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert note in err and "Traceback" not in err
    assert note in out.read_text()


def bad_log(good, tmp_path, case):
    """A copy of ``good`` cut short, of an unknown version, without belief, with ``top`` only, or without its end."""
    lines = good.read_text().splitlines()
    if case == "truncated":
        lines = lines[:8] + [lines[8][: len(lines[8]) // 2]]
    elif case in ("version", "no-belief", "top-only"):
        out = []
        for line in lines:
            r = json.loads(line)
            if r["type"] == "run" and case == "version":
                r["version"] = 9
            if r["type"] == "step" and case == "no-belief":
                r.pop("belief")
            if r["type"] == "step" and case == "top-only":
                r["belief"].pop("heat")
            out.append(json.dumps(r))
        lines = out
    elif case == "no-end":
        lines = [line for line in lines if '"type":"end"' not in line][:10]
    path = tmp_path / f"{case}.jsonl"
    path.write_text("\n".join(lines) + ("\n" if case != "truncated" else ""))
    return path


@pytest.mark.parametrize("content, message", [
    ("", "no run header"),
    ('{"type": "step", "episode": 0, "step": 0, "prey": 0}\n', "no run header"),
    ("\xff\xfe not text", "not UTF-8"),
])
def test_a_file_that_is_no_log_is_an_input_error(tmp_path, capsys, content, message):
    bad = tmp_path / "bad.jsonl"
    bad.write_bytes(content.encode("latin-1"))
    out = tmp_path / "x.html"
    assert main(["view", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and not out.exists()


def test_an_episode_not_in_the_log_is_named(tlppo_log, tmp_path, capsys):
    assert main(["view", str(tlppo_log), "--out", str(tmp_path / "x.html"), "--episode", "7"]) == 2
    err = capsys.readouterr().err
    assert "no episode 7" in err and "0, 1, 2" in err


def test_the_page_fetches_nothing(tlppo_log, tmp_path):
    out = tmp_path / "replay.html"
    write_replay(tlppo_log, out)
    html = out.read_text()
    assert "connect-src 'none'" in html and "default-src 'none'" in html
    assert "http://" not in html.replace("http://www.w3.org/2000/svg", "") and "https://" not in html
    assert "<script src" not in html and "<link" not in html


# -- the replay in a browser ---------------------------------------------------------------------------

def test_browser_replay_draws_the_log(browser, tlppo_log, tmp_path):
    """Browser: prey, predator (seen or hidden) and the chosen option at chosen steps are the log's; keys
    and the scrubber move through steps and episodes; nothing leaves the machine; no console error."""
    out = tmp_path / "replay.html"
    write_replay(tlppo_log, out)
    steps = records(tlppo_log)
    first = [s for s in steps if s["episode"] == 0]
    seen = next(i for i, s in enumerate(first) if s["seen"] >= 0)
    hidden = next(i for i, s in enumerate(first) if s["seen"] < 0)
    w = open_page(browser, out.as_uri(), "file://")
    page = w.page
    try:
        def check(step):
            assert int(w.attribute("#prey", "data-cell")) == step["prey"]
            assert int(w.attribute("#predator", "data-cell")) == step["predator"]
            assert w.attribute("#predator", "data-seen") == ("true" if step["seen"] >= 0 else "false")
            option = step.get("info", {}).get("option", step["decision"])
            assert int(w.attribute("#option", "data-cell")) == option
            assert w.text("#options tr.chosen td") == str(option)
            assert f"step {step['step']} " in w.text("#step-label")
            levels = step["belief"]["heat"]["levels"]
            top = levels.index("_")  # the most probable cell is drawn at the top level
            assert int(w.attribute(f'#cells [data-cell="{top}"]', "data-level")) == HEAT_LEVELS

        check(first[0])
        for _ in range(seen):
            page.keyboard.press("ArrowRight")
        check(first[seen])
        page.screenshot(path=str(tmp_path / "replay-seen.png"))
        page.keyboard.press("Home")
        for _ in range(hidden):
            page.keyboard.press("ArrowRight")
        check(first[hidden])
        page.screenshot(path=str(tmp_path / "replay-hidden.png"))
        # the scrubber: set as a drag would, then clicked at its right end
        page.eval_on_selector("#scrub", "(e, v) => { e.value = v; e.dispatchEvent(new Event('input')); }", len(first) - 1)
        check(first[-1])
        page.keyboard.press("End")
        end = records(tlppo_log, "end")[0]
        assert end["outcome"] in w.text("#outcome") and int(w.attribute("#prey", "data-cell")) == end["prey"]
        page.keyboard.press("Home")
        box = page.locator("#scrub").bounding_box()
        page.mouse.click(box["x"] + box["width"] - 2, box["y"] + box["height"] / 2)
        assert int(page.eval_on_selector("#scrub", "e => e.value")) == len(first)  # the end frame
        page.keyboard.press("Home")
        page.keyboard.press("Shift+ArrowRight")
        check(first[min(10, len(first) - 1)])
        # episodes: "]" and the select
        page.keyboard.press("]")
        second = [s for s in steps if s["episode"] == 1]
        check(second[0])
        page.select_option("#episode", "2")
        check([s for s in steps if s["episode"] == 2][0])
        # play: the frame advances by itself, and stops on space
        page.select_option("#speed", "25")
        page.keyboard.press("Home")
        page.click("#play")
        page.wait_for_function("() => Number(document.getElementById('scrub').value) >= 3")
        page.keyboard.press(" ")
        stopped = page.eval_on_selector("#scrub", "e => e.value")
        page.wait_for_timeout(200)
        assert page.eval_on_selector("#scrub", "e => e.value") == stopped and w.text("#play") == "\u25b6"
        page.screenshot(path=str(tmp_path / "replay-end.png"))
        w.clean()
    finally:
        page.close()
    assert all((tmp_path / f"replay-{n}.png").stat().st_size > 10_000 for n in ("seen", "hidden", "end"))


@pytest.mark.parametrize("case, note", [("truncated", "cut short"), ("version", "log version 9"), ("no-belief", "no belief")])
def test_browser_bad_logs_open_and_say_what_is_missing(browser, tlppo_log, tmp_path, case, note):
    """Browser: a log cut short, of an unknown version or without belief opens, with the note, and no console error."""
    out = tmp_path / f"{case}.html"
    write_replay(bad_log(tlppo_log, tmp_path, case), out)
    w = open_page(browser, out.as_uri(), "file://")
    try:
        assert note in w.text("#notes")
        assert int(w.attribute("#prey", "data-cell")) >= 0  # what there is, is drawn
        w.page.keyboard.press("End")
        w.page.keyboard.press("ArrowLeft")
        w.page.screenshot(path=str(tmp_path / f"{case}.png"))
        w.clean()
    finally:
        w.page.close()
