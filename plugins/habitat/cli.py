"""``hexplan habitat ...``: the lab's servers, the fake habitat, the prey guard, pre-flight checks, the bench."""

from __future__ import annotations

import json
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any, Optional

import typer

from hexplan.cli.options import KEY_VALUE
from hexplan.cli.signals import StopOnSignals
from hexplan.errors import ConfigError, HexplanError, Issue

LOOPBACK = "127.0.0.1"


def _check_host(host: str, allow_remote: bool) -> None:
    from hexplan_plugins.transports._link import is_loopback

    if not allow_remote and not is_loopback(host) and host != "0.0.0.0":
        raise ConfigError([Issue("--host", 0, 0, host, "not a loopback address: pass --allow-remote (no authentication on these services)")])
    if host == "0.0.0.0" and not allow_remote:
        raise ConfigError([Issue("--host", 0, 0, host, "every interface: pass --allow-remote to mean it")])


def _positive(**values: float) -> None:
    issues = [Issue(f"--{k.replace('_', '-')}", 0, 0, str(v), "must be > 0") for k, v in values.items() if not v > 0]
    if issues:
        raise ConfigError(issues)


def _ports(**ports: int) -> None:
    issues = [Issue(f"--{k.replace('_', '-')}", 0, 0, str(v), "must be a port 1-65535") for k, v in ports.items() if not 1 <= v <= 65535]
    if issues:
        raise ConfigError(issues)


def _problem(arena: Path, sets: list[str]):
    from hexplan.arena.load import load_arena, parse_overrides
    from hexplan.assemble import make_problem

    if not arena.is_file():
        raise ConfigError([Issue(str(arena), 0, 0, "", "arena file not found")])
    return make_problem(load_arena(arena, parse_overrides(sets)), side="world")


def _serve(server: Any, what: str, ready: Any) -> Any:
    """``server.serve(ready=ready)``, a refused port reported as one message."""
    try:
        return server.serve(ready=ready)
    except ConnectionError as exc:
        raise HexplanError(f"{what}: {exc}") from None


def add_habitat_commands(root: typer.Typer) -> None:
    from hexplan.cli.groups import group

    habitat = group(help="The lab's habitat: its servers, a fake habitat, the prey guard, checks and a bench (docs/habitat.md).")
    root.add_typer(habitat, name="habitat")

    @habitat.command("lab")
    def lab_command(
        service: str = typer.Argument(..., help="tracking or experiment."),
        port: int = typer.Option(..., "--port", help="Port to listen on (the lab's defaults: tracking 4510, experiment 4540)."),
        host: str = typer.Option(LOOPBACK, "--host", help="Interface to bind (the lab's own default is every interface)."),
        logs: Path = typer.Option(Path("experiments"), "--logs", help="Folder for the experiment service's files."),
        allow_remote: bool = typer.Option(False, "--allow-remote", help="Permit a non-loopback --host."),
    ) -> None:
        """Run the lab's own Python tracking or experiment server (PyPI), bound to loopback."""
        from hexplan_plugins.habitat.lab import SERVICES, serve_lab

        if service not in SERVICES:
            raise ConfigError([Issue("SERVICE", 0, 0, service, f"expected one of {', '.join(SERVICES)}")])
        _check_host(host, allow_remote)
        _ports(port=port)
        done = threading.Event()
        with StopOnSignals(done.set) as signals:
            serve_lab(service, host, port, logs, done)
        signals.exit_status()

    @habitat.command("fake")
    def fake_command(
        arena: Path = typer.Argument(..., help="Arena file (the one the agent runs)."),
        tracking_port: int = typer.Option(4510, "--tracking-port"),
        experiment_port: int = typer.Option(4540, "--experiment-port"),
        prey_port: int = typer.Option(4592, "--prey-port", help="Port of the fake prey controller."),
        predator_port: int = typer.Option(4590, "--predator-port", help="Port of the fake predator controller."),
        host: str = typer.Option(LOOPBACK, "--host"),
        fps: float = typer.Option(90.0, "--fps", help="Camera frames per second of habitat time."),
        time_scale: float = typer.Option(1.0, "--time-scale", help="Habitat seconds per wall second (> 1: faster, for tests)."),
        seed: int = typer.Option(0, "--seed", min=0, help="Seed: episode k's predator from (seed, k); frame loss from its own stream."),
        frame_loss: float = typer.Option(0.05, "--frame-loss", help="Probability that a frame is lost."),
        stall_episode: Optional[int] = typer.Option(None, "--stall-episode", help="Episode (0-based) in which the tracker stalls."),
        stall_at: float = typer.Option(0.5, "--stall-at", help="Seconds into that episode."),
        stall_for: float = typer.Option(2.0, "--stall-for", help="How long the tracker stalls, seconds."),
        prey_restart_episode: Optional[int] = typer.Option(None, "--prey-restart-episode", help="Episode in which the prey controller restarts."),
        prey_restart_at: float = typer.Option(0.5, "--prey-restart-at"),
        prey_restart_for: float = typer.Option(0.3, "--prey-restart-for", help="How long it is down, seconds."),
        tracker_restart_episode: Optional[int] = typer.Option(None, "--tracker-restart-episode",
                                                              help="Episode in which the camera tracker restarts (frame numbers from 1)."),
        tracker_restart_at: float = typer.Option(0.5, "--tracker-restart-at"),
        delay_episode: Optional[int] = typer.Option(None, "--delay-episode", help="Episode from which the tracker's steps leave late."),
        delay_at: float = typer.Option(0.5, "--delay-at", help="Seconds into that episode."),
        delay: float = typer.Option(0.0, "--delay", help="Wall seconds each step leaves late."),
        jitter: float = typer.Option(0.0, "--jitter", help="Plus a uniform draw in [0, JITTER] wall seconds."),
        allow_remote: bool = typer.Option(False, "--allow-remote"),
        sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena or plugin parameter: key.path=value."),
    ) -> None:
        """A fake habitat: tracker (90 fps, 5% frames lost), robot predator and prey robot with their controllers."""
        from hexplan_plugins.habitat.fake import FakeFaults, FakeHabitat

        _check_host(host, allow_remote)
        _ports(tracking_port=tracking_port, experiment_port=experiment_port, prey_port=prey_port, predator_port=predator_port)
        _positive(fps=fps, time_scale=time_scale)
        if not 0.0 <= frame_loss <= 1.0:
            raise ConfigError([Issue("--frame-loss", 0, 0, str(frame_loss), "a probability in [0, 1]")])
        if min(stall_at, stall_for, prey_restart_at, prey_restart_for, tracker_restart_at, delay_at, delay, jitter) < 0:
            raise ConfigError([Issue("--stall-at/--stall-for/--prey-restart-*/--tracker-restart-at/--delay*/--jitter", 0, 0, "",
                                     "must be >= 0")])
        problem = _problem(arena, sets)
        faults = FakeFaults(frame_loss=frame_loss, stall_episode=stall_episode, stall_at=stall_at, stall_for=stall_for,
                            prey_restart_episode=prey_restart_episode, prey_restart_at=prey_restart_at, prey_restart_for=prey_restart_for,
                            tracker_restart_episode=tracker_restart_episode, tracker_restart_at=tracker_restart_at,
                            delay_episode=delay_episode, delay_at=delay_at, delay_s=delay, jitter_s=jitter)
        fake = FakeHabitat(problem, host=host, tracking_port=tracking_port, experiment_port=experiment_port, prey_port=prey_port,
                           predator_port=predator_port, fps=fps, time_scale=time_scale, seed=seed, faults=faults)
        with StopOnSignals(fake.stop) as signals:
            report = _serve(fake, "fake habitat", lambda: print(f"fake habitat listening: prey controller {host}:{prey_port}, predator controller "
                                                                f"{host}:{predator_port} (world {problem.world.key})", file=sys.stderr, flush=True))
        typer.echo(json.dumps(report))
        signals.exit_status()

    @habitat.command("guard")
    def guard_command(
        port: int = typer.Option(4591, "--port", help="Port the agent sends destinations to."),
        prey_port: int = typer.Option(4592, "--prey-port", help="The prey controller's port."),
        experiment_port: int = typer.Option(4540, "--experiment-port"),
        host: str = typer.Option(LOOPBACK, "--host"),
        agent_timeout: float = typer.Option(1.0, "--agent-timeout", help="Seconds without a word from the agent before the robot is stopped."),
        request_timeout: float = typer.Option(1.0, "--request-timeout", help="Seconds to wait for any answer."),
        log: Optional[Path] = typer.Option(None, "--log", help="JSON-lines log of the guard's events."),
        allow_remote: bool = typer.Option(False, "--allow-remote"),
    ) -> None:
        """The prey controller's port for the agent, stopping the robot when the agent dies or falls silent."""
        from hexplan_plugins.habitat.guard import PreyGuard

        _check_host(host, allow_remote)
        _ports(port=port, prey_port=prey_port, experiment_port=experiment_port)
        _positive(agent_timeout=agent_timeout, request_timeout=request_timeout)
        guard = PreyGuard(host=host, port=port, prey_port=prey_port, experiment_port=experiment_port,
                          agent_timeout=agent_timeout, request_timeout=request_timeout, log=log)
        with StopOnSignals(guard.stop) as signals:
            counts = _serve(guard, "guard", lambda: print(f"guard listening on {host}:{port} for prey controller {host}:{prey_port}",
                                                          file=sys.stderr, flush=True))
        typer.echo(json.dumps({"guard": counts}))
        signals.exit_status()

    @habitat.command("check")
    def check_command(
        host: str = typer.Option(LOOPBACK, "--host"),
        tracking_port: int = typer.Option(4510, "--tracking-port"),
        experiment_port: int = typer.Option(4540, "--experiment-port"),
        prey_port: int = typer.Option(4591, "--prey-port", help="The guard's port (or the prey controller's)."),
        predator_port: int = typer.Option(4590, "--predator-port"),
        seconds: float = typer.Option(1.0, "--seconds", help="How long to listen to tracking."),
        timeout: float = typer.Option(1.0, "--timeout", help="Seconds to wait for each answer."),
        probe: bool = typer.Option(False, "--probe-controller",
                                   help="Also read the controllers' manifests and send the prey controller a stop (the rig's first session)."),
        allow_remote: bool = typer.Option(False, "--allow-remote"),
    ) -> None:
        """Pre-flight: every service answers, through the guard to the prey controller; tracking flows (frame rate, loss, clock)."""
        from hexplan_plugins.habitat.preflight import preflight

        _check_host(host, allow_remote)
        _ports(tracking_port=tracking_port, experiment_port=experiment_port, prey_port=prey_port, predator_port=predator_port)
        _positive(seconds=seconds, timeout=timeout)
        report = preflight(host, {"tracking": tracking_port, "experiment": experiment_port, "prey": prey_port,
                                  "predator": predator_port}, seconds, timeout, probe)
        typer.echo(json.dumps(report, indent=1))
        if not report["ok"]:
            raise typer.Exit(1)

    bench_group = next((g.typer_instance for g in root.registered_groups if g.name == "bench"), None)

    def bench_command(
        arena: Path = typer.Argument(..., help="Arena file."),
        planner: str = typer.Option("tlppo", "--planner", "-p"),
        budget: int = typer.Option(1000, "--budget", "-b", help="Branches per decision."),
        episodes: int = typer.Option(20, "--episodes", "-n", min=1),
        seed: int = typer.Option(0, "--seed", min=0),
        time_scale: float = typer.Option(1.0, "--time-scale", help="Habitat seconds per wall second (1: real time)."),
        belief: str = typer.Option("particle", "--filter", "-f"),
        compare: bool = typer.Option(False, "--compare", help="Also play the same episodes on sim-realtime."),
        workdir: Optional[Path] = typer.Option(None, "--workdir", help="Where logs and experiment files go (default: a temporary folder)."),
        sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena or plugin parameter: key.path=value."),
        as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
    ) -> None:
        """Play episodes in a fake habitat behind the lab's servers; frame-to-command latency from outside the agent, and survival."""
        from hexplan_plugins.habitat.benchmark import describe, run_bench

        _positive(time_scale=time_scale)
        if not arena.is_file():
            raise ConfigError([Issue(str(arena), 0, 0, "", "arena file not found")])
        folder = workdir or Path(tempfile.mkdtemp(prefix="hexplan-habitat-"))
        report: dict[str, Any] = run_bench(arena, planner, budget, episodes, seed, time_scale, belief, compare, folder, sets)
        typer.echo(json.dumps(report, indent=1) if as_json else describe(report))

    habitat.command("bench")(bench_command)
    if bench_group is not None:  # also as `hexplan bench habitat`, beside the other benchmarks
        bench_group.command("habitat")(bench_command)
