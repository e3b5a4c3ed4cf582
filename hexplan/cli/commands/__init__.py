"""The core's own commands; each module adds its command(s) to the app on import."""

from hexplan.cli.commands import plugins  # noqa: F401
from hexplan.cli.commands import run  # noqa: F401
from hexplan.cli.commands import validate  # noqa: F401
from hexplan.cli.commands import schema  # noqa: F401
from hexplan.cli.commands import render  # noqa: F401
from hexplan.cli.commands import view  # noqa: F401
from hexplan.cli.commands import sweep  # noqa: F401
from hexplan.cli.commands import plot  # noqa: F401
from hexplan.cli.commands import bench_world  # noqa: F401
from hexplan.cli.commands import bench_planners  # noqa: F401
from hexplan.cli.commands import lppo  # noqa: F401
from hexplan.cli.commands import bench_transport  # noqa: F401
from hexplan.cli.commands import bench_filters  # noqa: F401
from hexplan.cli.commands import bench_arenas  # noqa: F401
from hexplan.cli.commands import warmup  # noqa: F401
from hexplan.cli.commands import bench_startup  # noqa: F401
from hexplan.cli.commands import bench_gym  # noqa: F401
from hexplan.cli.commands import bench_overhead  # noqa: F401
from hexplan.cli.commands import reproduce  # noqa: F401
from hexplan.cli.commands import fit  # noqa: F401
from hexplan.cli.commands import score  # noqa: F401
from hexplan.cli.commands import bench_clock  # noqa: F401
