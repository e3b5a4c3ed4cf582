"""The habitat plugin's commands (entry-point group ``hexplan.commands``): ``hexplan habitat ...`` and
``hexplan bench habitat``. Light on purpose: it loads at every start-up (see :mod:`hexplan.plugins`)."""

from hexplan import hookimpl


@hookimpl
def register_commands(cli):
    from hexplan_plugins.habitat.cli import add_habitat_commands

    add_habitat_commands(cli.root)
