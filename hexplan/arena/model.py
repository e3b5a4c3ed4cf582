"""The validated arena: frozen dataclasses, every rule a declared parameter with its default and unit.

An :class:`Arena` is what a YAML arena file means once it has been resolved (``extends`` merged, the
rule preset applied, obstacle primitives expanded to cell ids) and validated. Everything downstream
(world precomputation, episodes, planners) reads only these dataclasses, never the YAML.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

Touch = Literal["blocks", "passes"]


@dataclass(frozen=True)
class VisibilityRule:
    """Line of sight between cell centres, blocked by the hexagonal tiles of obstacle cells.

    ``tiles``: ``"exact"`` pointy-top tiles that tile the layout, or ``"lab"``: the lab's tiles rotated
    by 0.5236 degrees (its C++ converts 30 degrees to radians twice), which reproduce its stored
    ``cell_visibility`` graphs. ``touch``: whether a sight line that only touches a tile (through a
    vertex or along an edge) is blocked. ``tile_scale``: tile circumradius as a fraction of the exact
    circumradius (spacing / sqrt 3).
    """

    tiles: Literal["exact", "lab"] = "exact"
    touch: Touch = "blocks"
    tile_scale: float = 1.0


@dataclass(frozen=True)
class PathRule:
    """Shortest paths on the movement graph; ``tie``: how equal-length next hops are chosen.

    ``"euclidean"`` (the lab's): the neighbour nearest in straight line to the destination, first in
    neighbour order on ties; ``"first"``: the first such neighbour in neighbour order.
    """

    tie: Literal["euclidean", "first"] = "euclidean"


@dataclass(frozen=True)
class LppoRule:
    """How locations where planning pays off are chosen (see docs/lppo.md).

    ``centrality``: ``"eigenvector"`` (true eigenvector centrality of the movement graph) or
    ``"truncated"`` (the lab's power iteration of ``depth`` steps from all ones).
    ``product``: derivative product with ``"absolute"`` or ``"signed"`` derivatives.
    ``select``: ``"top-k"`` (distinct values downward until at least ``k`` cells, ties kept),
    ``"threshold"`` (product >= ``threshold``) or ``"percent"`` (top ``percent`` % of free cells, ties kept).
    ``endpoints``: add start and goal to the set. ``options``: which LPPOs a cell may branch to:
    ``"unblocked"`` (the lab's: the shortest path passes no other LPPO) or ``"visible"`` (the paper's
    wording: LPPOs visible from the cell). ``forward``: keep a way forward to the goal from every
    cell: a cell none of whose options is nearer the goal gets the first LPPO on its shortest path
    there (or the goal) as an extra option (:func:`hexplan.world.lppo.forward_options`).
    ``zero_products``: whether top-k and percent may select cells whose product is 0 (``"keep"``, the
    lab's code) or stop before them (``"skip"``; see :func:`hexplan.world.lppo.select_lppo`).
    """

    centrality: Literal["eigenvector", "truncated"] = "truncated"
    depth: int = 3
    product: Literal["absolute", "signed"] = "absolute"
    select: Literal["top-k", "threshold", "percent"] = "top-k"
    k: int = 33
    threshold: float = 0.0
    percent: float = 10.0
    endpoints: bool = True
    options: Literal["unblocked", "visible"] = "unblocked"
    forward: bool = True
    zero_products: Literal["skip", "keep"] = "skip"


@dataclass(frozen=True)
class SpawnRule:
    """Where the predator starts.

    ``"hidden-far-third"`` (the paper): a free cell not visible from the start, among the third of all
    cells furthest (in metres) from the start, the goal excluded. ``"cellworld"`` (the lab's ``spawn_locations_old``): a free cell whose 6
    neighbours are free, farther than ``min_distance`` (canonical units) from the start and not visible
    from it. ``"cells"``: one of the listed ``cells``.
    """

    rule: Literal["hidden-far-third", "cellworld", "cells"] = "hidden-far-third"
    min_distance: float = 0.5
    cells: tuple[int, ...] = ()


@dataclass(frozen=True)
class PredatorRule:
    """The robot predator (the paper's Algorithm 1), as used by the ``reactive`` plugin.

    ``destinations``: where it wanders when it does not see the prey: ``"hidden"`` cells not visible to
    it (the paper) or ``"visible"`` ones (the lab's 2022 simulator). ``candidates``: which cells may be
    destinations: ``"free"`` or ``"open"`` (free cells whose 6 neighbours are free: the lab's
    ``predator_destinations``). ``own_cell``: whether its own cell is in that pool (``"included"``, the
    lab's 2022 simulator: drawing it means idling one turn) or not.

    ``speed``: cells per prey step; the fractional part is the probability of one more step.
    ``exploration_speed`` and ``pursuit_speed`` (0: ``speed``) replace it while wandering and while
    pursuing, as the lab's 2022 simulator had them; clocked worlds (``sim-realtime``, the rig, the fake
    habitat) play the same turns in time (:mod:`hexplan.clock`).

    ``randomness``: the probability of a uniformly random move among the 6 neighbour offsets (a wall:
    it stays). ``randomness_per``: ``"step"``, each sub-step after the speed draw; or ``"turn"``, the
    lab's 2022 rule: the whole turn is one random move, whatever the speed, and its state is unchanged.
    ``targeting``: ``"step"``, it re-targets (pursues a prey it sees, draws a destination on arrival)
    before every sub-step; or ``"turn"``, the lab's 2022 rule: destination and behaviour are chosen at
    the start of the turn and kept for all its sub-steps, then updated to the prey's cell if it sees the
    prey after moving. ``pursue_after_random_turn`` (``targeting: turn`` only): a random turn ends with
    that update too, as the lab's C++ does (its ``lab-2022.md`` reading, the preset, skips it). See
    docs/arena-dsl.md ("The predator's turn").
    """

    plugin: str = "reactive"
    destinations: Literal["hidden", "visible"] = "hidden"
    candidates: Literal["free", "open"] = "free"
    own_cell: Literal["excluded", "included"] = "excluded"
    speed: float = 1.0
    exploration_speed: float = 0.0
    pursuit_speed: float = 0.0
    randomness: float = 0.0
    randomness_per: Literal["step", "turn"] = "step"
    targeting: Literal["step", "turn"] = "step"
    pursue_after_random_turn: bool = False
    spawn: SpawnRule = field(default_factory=SpawnRule)

    def speeds(self) -> tuple[float, float]:
        """``(exploration, pursuit)`` speeds, each ``speed`` when not set."""
        return (self.exploration_speed or self.speed, self.pursuit_speed or self.speed)


@dataclass(frozen=True)
class ModelRule:
    """What the planners and belief filters assume, where it may differ from the world they play.

    ``predator``: the planners' model of the predator, with every key of ``predator:`` (its plugin
    included). A key the file does not set under ``model.predator`` is the world's, so an arena without
    a ``model:`` section plans with exactly the predator it plays against. The world (the simulator,
    the rig emulator, the fake habitat) always plays ``Arena.predator``; planners and filters only ever
    see the model. See docs/arena-dsl.md ("The planners' model") and docs/fitting.md.
    """

    predator: PredatorRule = field(default_factory=PredatorRule)


@dataclass(frozen=True)
class PreyRule:
    """The prey: ``speed`` in cells per step (lockstep) and metres per second (real time)."""

    speed_mps: float = 0.76


@dataclass(frozen=True)
class CaptureRule:
    """When the predator catches the prey.

    ``"same-cell"``: they share a cell. ``"radius"``: their centres are within ``radius`` cells
    (in units of the cell spacing) and, if ``line_of_sight``, the predator sees the prey.
    ``checked``: when the predator's turn is checked: after each ``"hop"``, or only where the ``"turn"``
    ends (the lab's 2022 simulator; the prey's own move is checked either way). The engine checks
    after each of the predator's sub-steps; under ``"turn"`` the ``reactive`` predator plays its whole
    turn as one sub-step.
    """

    rule: Literal["same-cell", "radius"] = "radius"
    radius: float = 2.5
    line_of_sight: bool = True
    checked: Literal["hop", "turn"] = "hop"


@dataclass(frozen=True)
class Rewards:
    """Per-step rewards the planners optimise, discounted by ``discount``.

    ``timeout``: the reward of reaching ``episode.max_steps`` with neither goal nor capture. A timeout is
    a failure, like a capture; valued at 0, a search that can see the episode's end prefers hiding
    until the time runs out to any risk of capture, and stalls.
    """

    step: float = -0.1
    discount: float = 0.99
    capture: float = -10.0
    goal: float = 10.0
    timeout: float = -10.0


@dataclass(frozen=True)
class EpisodeRule:
    """Episode limits: ``max_steps`` prey steps (a timeout is a failure)."""

    max_steps: int = 150


@dataclass(frozen=True)
class Arena:
    """A validated arena: layout, obstacles, rules and per-plugin parameters.

    ``obstacles`` are cell ids of the selected obstacle set. ``plugins`` maps a component name to its
    raw parameters (validated by the component's own parameter model when it is built).
    ``rules`` names the preset the defaults came from (``"paper"`` or ``"cellworld-2022"``).
    ``obstacle_set`` names the set used (``"inline"`` for a list under ``obstacles:``, ``"none"``
    when the file has no obstacles). ``locations`` maps each key path of the file it was loaded
    from (``"lppo.k"``, ``"plugins.tlppo.horizon"``, ``"obstacles[2]"``) to the ``(file, line, col)``
    of its value; ``source`` is that file.
    """

    name: str
    radius: int = 10
    spacing: float = 0.1097
    obstacles: tuple[int, ...] = ()
    obstacle_set: str = "default"
    start: int = 0
    goal: int = -1
    rules: str = "paper"
    visibility: VisibilityRule = field(default_factory=VisibilityRule)
    paths: PathRule = field(default_factory=PathRule)
    lppo: LppoRule = field(default_factory=LppoRule)
    predator: PredatorRule = field(default_factory=PredatorRule)
    prey: PreyRule = field(default_factory=PreyRule)
    capture: CaptureRule = field(default_factory=CaptureRule)
    rewards: Rewards = field(default_factory=Rewards)
    episode: EpisodeRule = field(default_factory=EpisodeRule)
    #: the planners' model; None (the default) is the world's own predator (filled in by __post_init__)
    model: ModelRule | None = None
    plugins: dict[str, dict[str, Any]] = field(default_factory=dict, compare=False, hash=False)
    source: str | None = field(default=None, compare=False, hash=False)
    description: str = field(default="", compare=False, hash=False)
    locations: dict[str, tuple[str, int, int]] = field(default_factory=dict, compare=False, hash=False, repr=False)

    def __post_init__(self) -> None:
        if self.goal < 0:
            object.__setattr__(self, "goal", 3 * self.radius * (self.radius + 1))
        if self.model is None:
            object.__setattr__(self, "model", ModelRule(predator=self.predator))

    @property
    def model_differs(self) -> bool:
        """Whether the planners' model of the predator is not the world's own."""
        assert self.model is not None
        return self.model.predator != self.predator

    def model_differences(self) -> dict[str, tuple[Any, Any]]:
        """``{"predator.key": (world's value, model's value)}`` for every key where the two differ."""
        assert self.model is not None
        world, model = asdict(self.predator), asdict(self.model.predator)
        out: dict[str, tuple[Any, Any]] = {}
        for k, v in world.items():
            if isinstance(v, dict):
                out.update({f"predator.{k}.{kk}": (vv, model[k][kk]) for kk, vv in v.items() if model[k][kk] != vv})
            elif model[k] != v:
                out[f"predator.{k}"] = (v, model[k])
        return out

    def model_arena(self) -> "Arena":
        """This arena as the planners' model has it: the same, with the model's predator as its predator."""
        if not self.model_differs:
            return self
        assert self.model is not None
        return replace(self, predator=self.model.predator, model=None)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (what the content hash and episode logs record)."""
        d = asdict(self)
        d.pop("source")
        d.pop("locations")
        if not self.model_differs:
            d.pop("model")  # the arena's hash, logs and digests as before a model: section existed
        return d

    def where(self, path: str) -> tuple[str, int, int]:
        """``(file, line, col)`` of key ``path``, or of its nearest enclosing key the file sets.

        ``(source or "<arena>", 0, 0)`` when neither the key nor any enclosing one came from a file.
        """
        while path:
            if path in self.locations:
                return self.locations[path]
            cut = max(path.rfind("."), path.rfind("["))
            path = path[:cut] if cut > 0 else ""
        return (self.source or "<arena>", 0, 0)

    def world_key(self) -> str:
        """Content hash of everything the world precomputation depends on."""
        d = self.to_dict()
        relevant = {k: d[k] for k in ("radius", "spacing", "obstacles", "start", "goal", "visibility", "paths", "lppo")}
        relevant["spawn"] = d["predator"]["spawn"]
        relevant["candidates"] = d["predator"]["candidates"]
        blob = json.dumps(relevant, sort_keys=True, default=list).encode()
        return hashlib.sha256(blob).hexdigest()[:16]
