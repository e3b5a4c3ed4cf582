"""The hooks a hexplan plugin may implement: one registration hook per component kind, and checks.

Each hook receives a ``register`` callback: ``register(name, factory, params=ParamsDataclass, help="...")``.
``params`` is a frozen dataclass of the component's parameters (defaults, types); the core validates
the arena file's ``plugins.<name>`` section and ``--set`` overrides against it and passes an instance
to ``factory``. See docs/plugins.md.
"""

import pluggy

hookspec = pluggy.HookspecMarker("hexplan")
hookimpl = pluggy.HookimplMarker("hexplan")


@hookspec
def register_planners(register):
    """Register planners: ``factory(problem, params) -> Planner``."""


@hookspec
def register_predators(register):
    """Register predator policies: ``factory(arena, params) -> PredatorModel``.

    ``register(..., rules=("speed", ...))`` names the arena's ``predator.*`` keys the model honours (of
    ``destinations``, ``speed``, ``randomness``); the core warns when an arena sets one it does not.
    """


@hookspec
def register_filters(register):
    """Register belief filters: ``factory(problem, params) -> BeliefFilter``."""


@hookspec
def register_transports(register):
    """Register transports: ``factory(problem, params, options) -> Transport`` (``options``: CLI settings)."""


@hookspec
def register_executors(register):
    """Register sweep executors: ``factory(params, options) -> Executor``."""


@hookspec
def register_commands(cli):
    """Add commands to the ``hexplan`` typer application ``cli``."""


@hookspec
def arena_warnings(arena, world, warn):
    """Warn about a valid arena on which a component will misbehave: call ``warn(key_path, message)``.

    ``arena`` is the :class:`hexplan.Arena`, ``world`` its :class:`hexplan.World`. ``hexplan validate``
    and ``hexplan run`` print the warnings with the position of ``key_path`` in the arena file.
    """
