"""Malformed arena files and overrides: exit status 2, every problem as file:line:col, no traceback."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import pytest

from hexplan.arena import load_arena, parse_overrides
from hexplan.cli import main
from hexplan.errors import ConfigError

LOCATED = re.compile(r"^error: (?P<file>[^:]+):(?P<line>\d+):(?P<col>\d+): (?P<path>[^:]+): (?P<message>.+)$")


def write(tmp_path: Path, text: str, name: str = "arena.yaml") -> Path:
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def validate(capsys, *args: str) -> tuple[int, str, list[str]]:
    rc = main(["validate", *args])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    return rc, out, lines


def located(lines: list[str]) -> list[dict[str, str]]:
    """The issues of ``lines`` that carry a file position; fails on any that does not."""
    found = []
    for line in lines:
        m = LOCATED.match(line)
        assert m, f"no file:line:col in {line!r}"
        found.append(m.groupdict())
    return found


def one(capsys, path: Path, *extra: str) -> dict[str, str]:
    rc, _, lines = validate(capsys, str(path), *extra)
    assert rc == 2
    issues = located(lines)
    assert len(issues) == 1, lines
    return issues[0]


def test_not_yaml(tmp_path, capsys):
    path = write(tmp_path, "name: x\nlayout: {radius: 10\nstart: 0\n")
    rc, _, lines = validate(capsys, str(path))
    assert rc == 2 and len(lines) == 1
    assert re.match(rf"^error: {re.escape(str(path))}:\d+:\d+: not valid YAML", lines[0])


def test_binary_garbage(tmp_path, capsys):
    path = tmp_path / "garbage.yaml"
    path.write_bytes(b"name: x\n\xff\xfe\x00\x01 obstacles: [1,\n")
    rc, _, lines = validate(capsys, str(path))
    assert rc == 2 and len(lines) == 1 and "not valid YAML" in lines[0]
    assert re.match(rf"^error: {re.escape(str(path))}:2:1: ", lines[0])


def test_control_character(tmp_path, capsys):
    path = write(tmp_path, "name: x\ndescription: a\x07b\n")
    rc, _, lines = validate(capsys, str(path))
    assert rc == 2 and "2:" in lines[0] and "U+0007" in lines[0]


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n", "---\n"])
def test_empty_file(tmp_path, capsys, text):
    path = write(tmp_path, text)
    rc, _, lines = validate(capsys, str(path))
    assert rc == 2 and len(lines) == 1 and "empty" in lines[0]


def test_not_a_mapping(tmp_path, capsys):
    path = write(tmp_path, "- 1\n- 2\n")
    rc, _, lines = validate(capsys, str(path))
    assert rc == 2 and "not a list" in lines[0]


def test_missing_file_and_directory(tmp_path, capsys):
    rc, _, lines = validate(capsys, str(tmp_path / "nope.yaml"), str(tmp_path))
    assert rc == 2 and len(lines) == 2
    assert "no such file" in lines[0] and "directory" in lines[1]


def test_wrong_types(tmp_path, capsys):
    path = write(tmp_path, """\
        name: typed
        layout: {radius: ten, spacing: true}
        predator:
          speed: [1]
          randomness: "0.1"
        capture:
          line_of_sight: 3
        lppo:
          select: top_k
        episode: 12
    """)
    rc, _, lines = validate(capsys, str(path))
    assert rc == 2
    issues = {i["path"]: i for i in located(lines)}
    assert set(issues) == {"layout.radius", "layout.spacing", "predator.speed", "predator.randomness",
                           "capture.line_of_sight", "lppo.select", "episode"}
    assert issues["layout.radius"]["line"] == "2" and issues["layout.radius"]["col"] == "18"
    assert "expected an integer, got a string 'ten'" in issues["layout.radius"]["message"]
    assert "expected a number, got a boolean" in issues["layout.spacing"]["message"]
    assert "expected true or false" in issues["capture.line_of_sight"]["message"]
    assert "did you mean 'top-k'" in issues["lppo.select"]["message"]
    assert "expected a mapping" in issues["episode"]["message"]


def test_out_of_range(tmp_path, capsys):
    path = write(tmp_path, """\
        layout: {radius: 0}
        predator: {speed: 0, randomness: 1.5, spawn: {min_distance: -1}}
        rewards: {discount: 0}
        lppo: {k: 0, percent: 120}
        episode: {max_steps: 0}
        capture: {radius: .nan}
    """)
    rc, _, lines = validate(capsys, str(path))
    issues = {i["path"]: i["message"] for i in located(lines)}
    assert rc == 2
    assert set(issues) == {"layout.radius", "predator.speed", "predator.randomness", "predator.spawn.min_distance",
                           "rewards.discount", "lppo.k", "lppo.percent", "episode.max_steps", "capture.radius"}
    assert issues["layout.radius"].startswith("must be >= 1")
    assert issues["predator.speed"].startswith("must be > 0")
    assert issues["predator.randomness"].startswith("must be <= 1")
    assert "finite" in issues["capture.radius"]


def test_unknown_keys_with_suggestions(tmp_path, capsys):
    path = write(tmp_path, """\
        name: keys
        obstacels: [5]
        radius: 4
        lppo: {centraliy: eigenvector}
        predator:
          spawn: {rul: cells}
    """)
    rc, _, lines = validate(capsys, str(path))
    issues = {i["path"]: i for i in located(lines)}
    assert rc == 2 and set(issues) == {"obstacels", "radius", "lppo.centraliy", "predator.spawn.rul"}
    assert "did you mean 'obstacles'" in issues["obstacels"]["message"]
    assert (issues["obstacels"]["line"], issues["obstacels"]["col"]) == ("2", "1")
    assert "'layout.radius'" in issues["radius"]["message"]
    assert "did you mean 'centrality'" in issues["lppo.centraliy"]["message"]
    assert "did you mean 'rule'" in issues["predator.spawn.rul"]["message"]


def test_cells_off_the_arena(tmp_path, capsys):
    path = write(tmp_path, """\
        layout: {radius: 3}
        start: [-7, 1]
        obstacles:
          - 37
          - [40, 0]
          - [1, 0]
          - line: [[0, 0], [8, 0]]
          - ring: {center: [1, 9], radius: 1}
          - blob: {center: "middle", radius: 1}
    """)
    rc, _, lines = validate(capsys, str(path))
    issues = {i["path"]: i for i in located(lines)}
    assert rc == 2
    assert "off the arena" in issues["start"]["message"]
    assert "ids run from 0 to 36" in issues["obstacles[0]"]["message"]
    assert (issues["obstacles[0]"]["line"], issues["obstacles[0]"]["col"]) == ("4", "5")
    assert "off the arena" in issues["obstacles[1]"]["message"]
    assert "x + y even" in issues["obstacles[2]"]["message"]
    assert "off the arena" in issues["obstacles[3].line[1]"]["message"]
    assert "off the arena" in issues["obstacles[4].ring.center"]["message"]
    assert "expected a cell" in issues["obstacles[5].blob.center"]["message"]


def test_goal_unreachable(tmp_path, capsys):
    path = write(tmp_path, """\
        layout: {radius: 5}
        goal: [10, 0]
        obstacles:
          - ring: {center: [10, 0], radius: 1}
    """)
    issue = one(capsys, path)
    assert issue["path"] == "goal" and (issue["line"], issue["col"]) == ("2", "7")
    assert "cannot be reached from start cell 0" in issue["message"]


def test_goal_unreachable_in_an_unused_set(tmp_path, capsys):
    path = write(tmp_path, """\
        layout: {radius: 5}
        obstacles: fine
        obstacle_sets:
          fine: [[0, 0]]
          closed:
            - line: [[-5, 5], [-5, -5]]
    """)
    issue = one(capsys, path)
    assert issue["path"] == "goal" and "obstacle_sets.closed" in issue["message"]


def test_start_or_goal_on_an_obstacle(tmp_path, capsys):
    path = write(tmp_path, """\
        layout: {radius: 4}
        start: [-8, 0]
        goal: 60
        obstacles:
          - [-8, 0]
          - blob: {center: 60, radius: 0}
    """)
    rc, _, lines = validate(capsys, str(path))
    issues = {i["path"]: i for i in located(lines)}
    assert rc == 2 and set(issues) == {"start", "goal"}
    assert (issues["start"]["line"], issues["start"]["col"]) == ("2", "8")
    assert "start cell 0 is an obstacle of obstacles (placed by obstacles[0])" in issues["start"]["message"]
    assert "placed by obstacles[1]" in issues["goal"]["message"]


def test_start_equals_goal(tmp_path, capsys):
    path = write(tmp_path, "start: 7\ngoal: [-17, -1]\n")
    issue = one(capsys, path)
    assert issue["path"] == "goal" and "same cell" in issue["message"]


def test_a_duplicate_key_does_not_hide_the_files_other_errors(tmp_path, capsys):
    path = write(tmp_path, """\
        name: dup
        name: again
        layout: {radius: -3}
        colour: blue
    """)
    rc, _, lines = validate(capsys, str(path))
    paths = {i["path"] for i in located(lines)}
    assert rc == 2 and {"name", "layout.radius", "colour"} <= paths, lines


def test_duplicate_keys_give_both_positions(tmp_path, capsys):
    path = write(tmp_path, """\
        name: dup
        lppo:
          k: 10
          depth: 2
          k: 12
        name: again
    """)
    rc, _, lines = validate(capsys, str(path))
    issues = located(lines)
    assert rc == 2 and len(issues) == 2
    by_path = {i["path"]: i for i in issues}
    assert (by_path["lppo.k"]["line"], by_path["lppo.k"]["col"]) == ("5", "3")
    assert "first defined at line 3, column 3" in by_path["lppo.k"]["message"]
    assert (by_path["name"]["line"], by_path["name"]["col"]) == ("6", "1")
    assert "first defined at line 1, column 1" in by_path["name"]["message"]


def test_unknown_preset(tmp_path, capsys):
    issue = one(capsys, write(tmp_path, "rules: cellworld2022\n"))
    assert issue["path"] == "rules" and "did you mean 'cellworld-2022'" in issue["message"]


def test_bad_extends(tmp_path, capsys):
    write(tmp_path, "name: base\nlayout: {radius: 5}\n", "base.yaml")
    missing = write(tmp_path, "extends: bsae.yaml\n", "missing.yaml")
    issue = one(capsys, missing)
    assert issue["path"] == "extends" and (issue["line"], issue["col"]) == ("1", "10")
    assert "no arena file 'bsae.yaml'" in issue["message"] and "did you mean 'base.yaml'" in issue["message"]

    not_text = write(tmp_path, "extends: [base.yaml]\n", "list.yaml")
    assert "expected the path of another arena file" in one(capsys, not_text)["message"]

    write(tmp_path, "extends: b.yaml\n", "a.yaml")
    write(tmp_path, "extends: c.yaml\n", "b.yaml")
    cyc = write(tmp_path, "extends: a.yaml\n", "c.yaml")
    issue = one(capsys, cyc)
    assert issue["path"] == "extends" and "extends itself" in issue["message"]
    assert re.search(r"c\.yaml -> .*a\.yaml -> .*b\.yaml -> .*c\.yaml", issue["message"])

    write(tmp_path, "name: broken\nlayout: [radius\n", "broken.yaml")
    child = write(tmp_path, "extends: broken.yaml\n", "child.yaml")
    issue = one(capsys, child)
    assert issue["file"].endswith("broken.yaml") and "not valid YAML" in f"{issue['path']}: {issue['message']}"

    self_ref = write(tmp_path, "extends: self.yaml\n", "self.yaml")
    assert "extends itself" in one(capsys, self_ref)["message"]


def test_errors_in_a_base_file_name_the_base(tmp_path, capsys):
    write(tmp_path, "layout: {radius: 5}\npredator: {speed: -1}\n", "sub/base.yaml")
    child = write(tmp_path, "extends: sub/base.yaml\nlppo: {k: 0}\n", "child.yaml")
    rc, _, lines = validate(capsys, str(child))
    issues = {i["path"]: i for i in located(lines)}
    assert rc == 2
    assert issues["predator.speed"]["file"] == str(tmp_path / "sub" / "base.yaml")
    assert issues["predator.speed"]["line"] == "2"
    assert issues["lppo.k"]["file"] == str(child)


def test_unknown_components_suggest_names(tmp_path, capsys):
    path = write(tmp_path, """\
        predator: {plugin: reactiv}
        plugins:
          reactve: {tries: 3}
          reactive: {tris: 3, tries: many}
    """)
    rc, _, lines = validate(capsys, str(path))
    issues = {i["path"]: i for i in located(lines)}
    assert rc == 2
    assert "unknown predator 'reactiv' (did you mean 'reactive'?)" in issues["predator.plugin"]["message"]
    assert "unknown component 'reactve' (did you mean 'reactive'?)" in issues["plugins.reactve"]["message"]
    assert "did you mean 'tries'" in issues["plugins.reactive.tris"]["message"]
    assert (issues["plugins.reactive.tries"]["line"], issues["plugins.reactive.tries"]["col"]) == ("4", "30")
    assert "expected an integer" in issues["plugins.reactive.tries"]["message"]


def test_obstacle_set_problems(tmp_path, capsys):
    path = write(tmp_path, """\
        obstacles: wals
        obstacle_sets:
          walls: [[0, 0]]
          loop_a: [{set: loop_b}]
          loop_b: [{set: loop_a}]
          odd: [{ring: {center: [0, 0]}}, {circle: 3}, {line: [1, 2], ring: {}}]
    """)
    rc, _, lines = validate(capsys, str(path))
    issues = located(lines)
    text = "\n".join(f"{i['path']}: {i['message']}" for i in issues)
    assert rc == 2
    assert "obstacles: unknown obstacle set 'wals' (did you mean 'walls'?)" in text
    assert "include each other: loop_a -> loop_b -> loop_a" in text
    assert "ring needs radius" in text
    assert "unknown obstacle primitive 'circle'" in text
    assert "exactly one key" in text


def test_sets_without_a_choice(tmp_path, capsys):
    issue = one(capsys, write(tmp_path, "obstacle_sets: {a: [1], b: [2]}\n"))
    assert issue["path"] == "obstacles" and "none chosen" in issue["message"]


def test_all_problems_at_once(tmp_path, capsys):
    path = write(tmp_path, """\
        name: 3
        rules: papr
        layout: {radius: 10, spacng: 1}
        goal: 400
        lppo: {k: 0}
        predator: {speed: fast}
        episode: {max_steps: -5}
    """)
    rc, _, lines = validate(capsys, str(path))
    issues = located(lines)
    assert rc == 2 and len(issues) == 7
    assert [int(i["line"]) for i in issues] == sorted(int(i["line"]) for i in issues)


def test_several_files_report_together(tmp_path, capsys):
    good = write(tmp_path, "name: good\n", "good.yaml")
    bad1 = write(tmp_path, "lppo: {k: x}\n", "bad1.yaml")
    bad2 = write(tmp_path, "goal: -3\n", "bad2.yaml")
    rc, _, lines = validate(capsys, str(good), str(bad1), str(bad2))
    files = {i["file"] for i in located(lines)}
    assert rc == 2 and files == {str(bad1), str(bad2)}


# --set overrides -----------------------------------------------------------------------------------


def test_overrides_are_validated_and_named(tmp_path, capsys):
    path = write(tmp_path, "name: o\n")
    rc, _, lines = validate(capsys, str(path), "--set", "lppo.k=abc", "--set", "lppo.kk=3",
                            "--set", "name.x=1", "--set", "obstacles=[[99, 1]]")
    assert rc == 2
    assert all(line.startswith("error: --set: ") for line in lines), lines
    text = "\n".join(lines)
    assert "lppo.k: expected an integer, got a string 'abc'" in text
    assert "lppo.kk: unknown key 'kk' (did you mean 'k'?)" in text
    assert "name.x: name is a string, not a mapping" in text
    assert "obstacles[0]: [99, 1] is off the arena" in text


@pytest.mark.parametrize("pair, message", [
    ("novalue", "expected key.path=value"),
    ("=3", "expected key.path=value"),
    ("lppo..k=3", "names joined by dots"),
    ("lppo.k=[1,", "is not YAML"),
])
def test_malformed_overrides(tmp_path, capsys, pair, message):
    path = write(tmp_path, "name: o\n")
    rc, _, lines = validate(capsys, str(path), "--set", pair)
    assert rc == 2 and len(lines) == 1 and message in lines[0] and lines[0].startswith("error: --set")


def test_parse_overrides_values():
    assert parse_overrides(["lppo.k=20", "rules=cellworld-2022", "obstacles=[1, [2, 0]]", "capture.line_of_sight=false"]) == [
        ("lppo.k", 20), ("rules", "cellworld-2022"), ("obstacles", [1, [2, 0]]), ("capture.line_of_sight", False)]
    with pytest.raises(ConfigError) as err:
        parse_overrides(["a", "b=[", "c=1"])
    assert len(err.value.issues) == 2


def test_load_arena_raises_config_error_with_issues(tmp_path):
    path = write(tmp_path, "lppo: {k: 0}\ngoal: 999\n")
    with pytest.raises(ConfigError) as err:
        load_arena(path)
    assert err.value.exit_code == 2
    assert [(i.path, i.line) for i in err.value.issues] == [("lppo.k", 1), ("goal", 2)]


def test_keys_with_line_breaks_stay_on_one_line(tmp_path, capsys):
    # "\N" is YAML for U+0085, which str.splitlines() treats as a line break
    path = write(tmp_path, '"\\N": 1\n"a\\nb": 2\n')
    rc, _, lines = validate(capsys, str(path))
    issues = located(lines)
    assert rc == 2 and [i["path"] for i in issues] == ["\\x85", "a\\nb"]


def test_a_component_whose_plugin_failed_says_so():
    from types import SimpleNamespace

    from hexplan.arena.checks import _failed_hint

    reg = SimpleNamespace(failures=[SimpleNamespace(name="tlppo", distribution="hexplan", error="ImportError: numba")])
    assert _failed_hint(reg, "tlppo") == " (plugin 'tlppo' from hexplan failed to load: ImportError: numba)"
    assert _failed_hint(reg, "pomcp") == ""


# -- hostile files (issue 26): every one a positioned error, exit 2, no traceback ----------------------


@pytest.mark.parametrize("value, kind", [("maybe", "bool"), ("''", "int"), ("''", "float"), ("x", "timestamp"), ("'-'", "int")])
def test_values_pyyaml_cannot_construct_are_positioned_errors(tmp_path, capsys, value, kind):
    path = write(tmp_path, f"layout: {{radius: 3}}\nx: !!{kind} {value}\n")
    rc, _, lines = validate(capsys, str(path))
    (issue,) = located(lines)
    assert rc == 2 and (issue["line"], issue["col"], issue["path"]) == ("2", "4", "x")
    assert f"is not a valid !!{kind}" in issue["message"]


@pytest.mark.parametrize("text", [
    "x: " + "[" * 1000 + "]" * 1000,
    "x: " + "{a: " * 1000 + "1" + "}" * 1000,
    "x:\n" + "".join("  " * i + "- \n" for i in range(400)),
])
def test_deep_nesting_is_refused_at_its_line(tmp_path, capsys, text):
    path = write(tmp_path, "layout: {radius: 3}\n" + text + "\n")
    rc, _, lines = validate(capsys, str(path))
    (line,) = lines
    m = re.match(rf"^error: {re.escape(str(path))}:(\d+):(\d+): nested more than 64 levels deep$", line)
    assert rc == 2 and m and int(m.group(1)) >= 2, line


def test_a_file_of_too_many_values_is_refused_while_read(tmp_path, capsys):
    from hexplan.limits import MAX_NODES

    path = write(tmp_path, "layout: {radius: 3}\n" + "".join(f"k{i}: 1\n" for i in range(MAX_NODES // 2 + 10)))
    rc, _, lines = validate(capsys, str(path))
    (line,) = lines
    assert rc == 2 and re.match(rf"^error: {re.escape(str(path))}:\d+:\d+: more than {MAX_NODES:,} YAML values", line)


@pytest.mark.parametrize("cyclic", [False, True])
def test_a_long_chain_of_obstacle_sets_is_refused_without_recursion(tmp_path, capsys, cyclic):
    n = 400
    last = "  s{n}: [5]\n".format(n=n) if not cyclic else ""
    sets = "".join(f"  s{i}: [{{set: s{(i + 1) % n if cyclic else i + 1}}}]\n" for i in range(n)) + last
    path = write(tmp_path, "layout: {radius: 4}\nobstacle_sets:\n" + sets + "obstacles: s0\n")
    rc, _, lines = validate(capsys, str(path))
    issues = located(lines)
    assert rc == 2 and issues and all("more than 64 deep" in i["message"] for i in issues)
    # where s63 names s64 (line 3 + 63)
    assert issues[0]["path"] == "obstacle_sets.s64" and issues[0]["line"] == "66"


def test_a_short_chain_of_sets_and_a_cycle_still_work(tmp_path, capsys):
    chain = write(tmp_path, """\
        layout: {radius: 4}
        obstacle_sets:
          a: [{set: b}, 1]
          b: [{set: c}, {clear: [{set: d}]}]
          c: [2, 3]
          d: [3]
        obstacles: a
    """, "chain.yaml")
    assert load_arena(chain).obstacles == (1, 2)
    loop = write(tmp_path, "layout: {radius: 4}\nobstacle_sets:\n  a: [{set: b}]\n  b: [{clear: [{set: a}]}]\nobstacles: a\n", "loop.yaml")
    rc, _, lines = validate(capsys, str(loop))
    assert rc == 2 and any("obstacle sets include each other: a -> b -> a" in i["message"] for i in located(lines))


def test_obstacles_past_the_load_budget_are_refused_before_they_are_placed(tmp_path, capsys):
    from hexplan.limits import OBSTACLE_WORK

    blob = 3 * 60 * 61 + 1  # a blob of radius 60 covers a radius-60 layout
    items = OBSTACLE_WORK // blob + 2
    path = write(tmp_path, "layout: {radius: 60}\nobstacles:\n" + "  - blob: {center: 0, radius: 60}\n" * items)
    rc, _, lines = validate(capsys, str(path))
    (issue,) = located(lines)
    assert rc == 2 and f"the load budget of {OBSTACLE_WORK:,} cell placements" in issue["message"]
    assert issue["path"] == f"obstacles[{OBSTACLE_WORK // blob}].blob"


def test_extends_through_a_loop_of_links(tmp_path, capsys):
    (tmp_path / "self.yaml").symlink_to("self.yaml")
    (tmp_path / "a.yaml").symlink_to("b.yaml")
    (tmp_path / "b.yaml").symlink_to("a.yaml")
    for name in ("self.yaml", "a.yaml"):
        path = write(tmp_path, f"extends: {name}\nlayout: {{radius: 3}}\n", f"x-{name}")
        rc, _, lines = validate(capsys, str(path))
        (issue,) = located(lines)
        assert rc == 2 and issue["path"] == "extends" and (issue["line"], issue["col"]) == ("1", "10")


SECRET = "password: hunter2\ntoken: s3cr3t\n"


@pytest.mark.parametrize("target", ["/etc/passwd", "secret.txt", "link.yaml", "secret.yaml", "../outside/base.yaml", "sub"])
def test_extends_reads_only_arena_files_and_never_echoes_others(tmp_path, capsys, target):
    home = tmp_path / "arenas"
    (home / "sub").mkdir(parents=True)
    (home / "secret.txt").write_text(SECRET)
    (home / "secret.yaml").write_text(SECRET)
    (home / "link.yaml").symlink_to(home / "secret.txt")
    write(tmp_path, "layout: {radius: 3}\n", "outside/base.yaml")
    path = write(home, f"extends: {target}\nlayout: {{radius: 3}}\n")
    rc = main(["validate", str(path)])
    out, err = capsys.readouterr()
    assert rc == 2 and "Traceback" not in err
    assert "hunter2" not in err + out and "password" not in err + out and "root:" not in err + out
    (line,) = [x for x in err.splitlines() if x.startswith("error:")]
    assert line.startswith(f"error: {path}:1:10: extends: ")


def test_extends_from_allows_another_folder(tmp_path, capsys, monkeypatch):
    base = write(tmp_path, "layout: {radius: 3}\nstart: 1\n", "shared/base.yaml")
    path = write(tmp_path, "extends: ../shared/base.yaml\n", "mine/arena.yaml")
    with pytest.raises(ConfigError, match="outside the arena's folder"):
        load_arena(path)
    monkeypatch.setenv("HEXPLAN_EXTENDS_FROM", "")  # restored after main() sets it
    assert main(["--extends-from", str(base.parent), "validate", str(path)]) == 0
    out, err = capsys.readouterr()
    assert f"OK {path}" in out + err and "error" not in err
