"""``hexplan rig ARENA --listen ENDPOINT``: the rig emulator as a command (added by the zenoh plugin)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from hexplan.cli.options import KEY_VALUE
from hexplan.cli.signals import StopOnSignals
from hexplan.errors import ConfigError, Issue
from hexplan.limits import out_of_range

#: Upper limits of ``hexplan rig``'s rates and times (docs/cli.md, "Input limits"): the emulator's
#: loop runs at the tracking rate, and faster than a thousand world seconds per wall second it
#: would only measure its own overhead.
MAX_TIME_SCALE = 1_000.0
MAX_TRACKING_HZ = 1_000.0
MAX_AGENT_TIMEOUT_S = 3_600.0
MAX_NOISE_M = 10.0


def add_rig_command(root: typer.Typer) -> None:
    @root.command("rig")
    def rig_command(
        arena: Path = typer.Argument(..., help="Arena file (the same one the agent runs)."),
        listen: Optional[str] = typer.Option(None, "--listen", help="Zenoh endpoint to listen on (default tcp/127.0.0.1:7447, or the --zenoh-config file's; loopback unless --allow-remote or --zenoh-config)."),
        rig: str = typer.Option("rig", "--rig", help="Rig name in the key expressions hexplan/<rig>/..."),
        time_scale: float = typer.Option(1.0, "--time-scale", help="World seconds per wall second (> 1: faster than real time)."),
        noise: float = typer.Option(0.0, "--noise", help="Tracking noise: standard deviation of positions, metres."),
        late: str = typer.Option("hold", "--late", help="A prey step with no command: hold or heading."),
        loss: float = typer.Option(0.0, "--loss", help="Probability that a message (either way) is lost."),
        delay: float = typer.Option(0.0, "--delay", help="Delay added to every message, ms of world time."),
        jitter: float = typer.Option(0.0, "--jitter", help="Extra uniform delay in [0, JITTER] ms per message (reorders)."),
        disconnect_at: Optional[float] = typer.Option(None, "--disconnect-at", help="Drop the link S world seconds after the first episode starts."),
        disconnect_for: float = typer.Option(0.0, "--disconnect-for", help="How long the link stays down, world seconds."),
        malformed: float = typer.Option(0.0, "--malformed", help="Probability that an outgoing message is corrupted."),
        seed: int = typer.Option(0, "--seed", min=0, help="Seed of the fault and noise stream (episodes are seeded by the agent)."),
        tracking_hz: float = typer.Option(30.0, "--tracking-hz", help="Tracking rate, Hz of world time (plus one at every prey step)."),
        agent_timeout: float = typer.Option(1.0, "--agent-timeout", help="Wall seconds without a word from the agent before its episode is interrupted."),
        zenoh_config: Optional[Path] = typer.Option(None, "--zenoh-config", help="Zenoh configuration file (TLS, user/password; see docs/rig.md); its endpoints, scouting and auth replace the defaults."),
        key_file: Optional[Path] = typer.Option(None, "--key", help="The rig's key file (agents log in with it; made 0600 if absent). Default ~/.config/hexplan/rig-keys/<rig>.key."),
        allow_remote: bool = typer.Option(False, "--allow-remote", help="Permit a non-loopback --listen endpoint."),
        lockstep: bool = typer.Option(False, "--lockstep", help="Step as soon as a command arrives (measures the link alone)."),
        sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena or plugin parameter: key.path=value."),
    ) -> None:
        """Emulate a rig: a simulated robot predator and tracked prey, speaking docs/protocol.md over Zenoh."""
        from hexplan.arena.load import load_arena, parse_overrides
        from hexplan.assemble import make_problem
        from hexplan_plugins.transports._clock import LATE_POLICIES
        from hexplan_plugins.transports._protocol import RIG_NAME
        from hexplan_plugins.transports._rig import LinkFaults, RigEmulator

        faults = LinkFaults(loss=loss, delay_ms=delay, jitter_ms=jitter, disconnect_at=disconnect_at,
                            disconnect_for=disconnect_for, malformed=malformed)
        issues = [Issue(flag, 0, 0, "", msg) for flag, msg in faults.problems()]
        if late not in LATE_POLICIES:
            issues.append(Issue("--late", 0, 0, "", f"expected one of {', '.join(LATE_POLICIES)}"))
        if not RIG_NAME.fullmatch(rig):
            issues.append(Issue("--rig", 0, 0, "", "1-64 letters, digits, '_' or '-'"))
        for flag, v, low, high in (("--time-scale", time_scale, 0.0, MAX_TIME_SCALE), ("--tracking-hz", tracking_hz, 0.0, MAX_TRACKING_HZ),
                                   ("--agent-timeout", agent_timeout, 0.0, MAX_AGENT_TIMEOUT_S), ("--noise", noise, None, MAX_NOISE_M)):
            problem = out_of_range(v, low or 0.0, high, exclude_low=low is not None)
            if problem:
                issues.append(Issue(flag, 0, 0, "", problem))
        if not arena.is_file():
            issues.append(Issue(str(arena), 0, 0, "", "arena file not found"))
        if issues:
            raise ConfigError(issues)
        problem = make_problem(load_arena(arena, parse_overrides(sets)), side="world")
        emulator = RigEmulator(problem, listen, rig=rig, time_scale=time_scale, noise_m=noise, late=late, faults=faults,
                               seed=seed, tracking_hz=tracking_hz, agent_timeout=agent_timeout,
                               config_file=str(zenoh_config) if zenoh_config else None, allow_remote=allow_remote,
                               lockstep=lockstep, key_file=str(key_file) if key_file else None)

        def ready() -> None:
            auth = f"key {emulator.key_file}" if emulator.key_file is not None else f"auth from {zenoh_config}"
            print(f"rig {rig!r} listening on {emulator.listen} (world {problem.world.key}, time scale {time_scale:g}, {auth})",
                  file=sys.stderr, flush=True)

        with StopOnSignals(emulator.stop) as signals:
            counts = emulator.serve(ready=ready)
        typer.echo(json.dumps({"rig": rig, "faults": counts}))
        signals.exit_status()
