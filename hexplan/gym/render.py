"""``render_mode="rgb_array"`` frames: the arena's tiles, both paths so far, the belief as a heat map."""

from __future__ import annotations

import math

import numpy as np

FREE, OBSTACLE, GOAL, START = (246, 246, 246), (52, 56, 64), (233, 196, 106), (38, 70, 83)
PREY, PREDATOR = (29, 78, 216), (220, 38, 38)


class Painter:
    """Draws frames of one arena with Pillow; the tiles are laid out once."""

    def __init__(self, problem, width: int = 480):
        world = problem.world
        pos = np.asarray(world.arrays().positions, dtype=np.float64)  # in cell spacings
        self.free = np.asarray(world.free, dtype=bool)
        self.start, self.goal = int(world.start), int(world.goal)
        lo, hi = pos.min(axis=0) - 1.0, pos.max(axis=0) + 1.0
        self.scale = width / (hi[0] - lo[0])
        self.size = (width, int(math.ceil((hi[1] - lo[1]) * self.scale)))
        # image rows grow downwards: flip y
        self.centres = np.column_stack(((pos[:, 0] - lo[0]) * self.scale, (hi[1] - pos[:, 1]) * self.scale))
        angles = np.radians(60.0 * np.arange(6))
        r = self.scale / math.sqrt(3.0)
        self.tiles = self.centres[:, None, :] + r * np.column_stack((np.sin(angles), np.cos(angles)))[None, :, :]

    def draw(self, trail: list[tuple[int, int, bool]], belief: np.ndarray | None = None) -> np.ndarray:
        """An ``(H, W, 3)`` uint8 frame; ``trail`` holds ``(prey, predator, seen)`` per step so far."""
        from PIL import Image, ImageDraw

        image = Image.new("RGB", self.size, (255, 255, 255))
        pen = ImageDraw.Draw(image)
        peak = float(belief.max()) if belief is not None and belief.size and belief.max() > 0 else 0.0
        for cell, poly in enumerate(self.tiles):
            colour = FREE if self.free[cell] else OBSTACLE
            if self.free[cell] and peak > 0 and belief[cell] > 0:
                t = float(belief[cell]) / peak
                colour = (255, int(240 - 150 * t), int(200 - 180 * t))
            if cell == self.goal:
                colour = GOAL
            elif cell == self.start:
                colour = START
            pen.polygon([tuple(p) for p in poly], fill=colour, outline=(208, 208, 208))
        for index, colour in ((0, PREY), (1, PREDATOR)):
            path = [tuple(self.centres[step[index]]) for step in trail if step[index] >= 0]
            if len(path) > 1:
                pen.line(path, fill=colour, width=2)
            if path:
                x, y = path[-1]
                d = self.scale * 0.35
                pen.ellipse((x - d, y - d, x + d, y + d), fill=colour)
        return np.asarray(image, dtype=np.uint8)
