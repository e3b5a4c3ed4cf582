"""World precomputation: movement graph, shortest paths, visibility, centrality, LPPO and options."""

from hexplan.world.build import build_world, compute_world
from hexplan.world.model import World, WorldArrays

__all__ = ["World", "WorldArrays", "build_world", "compute_world"]
