"""World precomputation: movement graph, shortest paths, visibility, centrality, LPPO and options.

``World`` and ``WorldArrays`` are plain data; ``build_world`` and ``compute_world`` compile numba
kernels, so they (and numba) are imported on first use, not with the package.
"""

from hexplan.world.model import World, WorldArrays

__all__ = ["World", "WorldArrays", "build_world", "compute_world"]


def __getattr__(name: str):
    if name in ("build_world", "compute_world"):
        from hexplan.world import build

        return getattr(build, name)
    raise AttributeError(f"module 'hexplan.world' has no attribute {name!r}")
