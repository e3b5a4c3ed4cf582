"""The wanderer's exact one-turn distribution over cells (``PredatorModel.transition``), in numpy."""

from __future__ import annotations

import numpy as np

from hexplan.rules import capture_mask


class WandererTransition:
    """One turn: ``moves`` sub-steps (``floor(speed)`` or one more), each a chase or a uniform wander,
    with mass that a capture ends dropped after the prey's move and after every sub-step."""

    def __init__(self, w, params, capture):
        self.w, self.capture = w, capture
        speed, self.stay = float(params[0]), float(params[1])
        whole = int(speed)
        self.reach = whole + (1 if speed > whole else 0)
        self.p_moves = {whole: 1.0 - (speed - whole)}
        if speed > whole:
            self.p_moves[whole + 1] = speed - whole
        n = len(w.positions)
        self.wander = np.zeros((n, n))  # one sub-step of a cell that does not see the prey
        for c in w.free_cells:
            nb = w.neighbours[c][w.neighbours[c] >= 0]
            if nb.size == 0:
                self.wander[c, c] = 1.0
            else:
                self.wander[c, c] += self.stay
                self.wander[c, nb] += (1.0 - self.stay) / nb.size
        self._rows: dict[int, np.ndarray] = {}

    def _substep(self, prey: int) -> np.ndarray:
        t = self._rows.get(prey)
        if t is None:
            t = self.wander.copy()
            for c in np.flatnonzero(self.w.visible[:, prey]):  # cells that see the prey chase it
                t[c] = 0.0
                nxt = self.w.next_hop[c, prey]
                t[c, nxt if nxt >= 0 else c] = 1.0
            self._rows[prey] = t
        return t

    def turn(self, belief: np.ndarray, prey: int) -> np.ndarray:
        alive = ~capture_mask(self.w, prey, *self.capture)
        t = self._substep(int(prey))
        b = np.asarray(belief, dtype=np.float64) * alive
        out = np.zeros_like(b)
        for k in range(self.reach + 1):
            if k in self.p_moves:
                out += self.p_moves[k] * b
            b = (b @ t) * alive
        return out
