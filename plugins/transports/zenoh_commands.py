"""The zenoh plugin's command (entry-point group ``hexplan.commands``): ``hexplan rig``, the rig emulator.
Light on purpose: it loads at every start-up (see :mod:`hexplan.plugins`)."""

from hexplan import hookimpl


@hookimpl
def register_commands(cli):
    from hexplan_plugins.transports._rig_cli import add_rig_command

    add_rig_command(cli.root)
