"""The likelihood of recorded tracks under a predator model: its own kernels, replayed.

:class:`TrackLikelihood` estimates ``log p(track | model)`` for every track by a bootstrap particle
filter over the predator's hidden state (:mod:`hexplan.fitting._kernels`), with the model's ``spawn``,
``place``, ``moves`` and ``step`` kernels: the same code the simulator plays, so any predator plugin can
be fitted and what is fitted is exactly what the planners will assume. Every model is scored with the
same random streams per track (common random numbers), so that differences between two models'
estimates are not swamped by the estimator's own noise.

The last transition of an episode that ended in a capture or at the goal is not in its track (the
turn was cut short by the end), and a transition is only scored when the episode went on after it:
the prey was not caught by it.
"""

from __future__ import annotations

from typing import Any, Sequence

import numba
import numpy as np

from hexplan.components import PredatorModel
from hexplan.fitting.tracks import Track
from hexplan.kernels import bind
from hexplan.rng import stream
from hexplan.rules import capture_args


@numba.njit(cache=True)
def place_everywhere(w, params, cell, prey, rng, state):
    """``place`` for a model without one: every element of the state is ``cell``."""
    for i in range(state.shape[0]):
        state[i] = cell


def kernels_for(model: PredatorModel) -> Any:
    """:mod:`hexplan.fitting._kernels` bound to ``model``'s kernels (compiled once, cached on disk)."""
    from hexplan.fitting import _kernels

    return bind(_kernels, predator_spawn=model.spawn, predator_step=model.step, predator_moves=model.moves,
                predator_place=model.place or place_everywhere)


class TrackLikelihood:
    """Log-likelihoods of ``tracks`` on ``problem``'s world under predator models of one plugin.

    ``full``: the tracks hold the predator at every step (the habitat's tracker sees both animals);
    else only where the prey saw it. ``particles``: the filter's size (the estimate's noise falls as
    its square root). ``seed``: the streams, one per track, the same for every model scored.
    """

    def __init__(self, problem: Any, tracks: Sequence[Track], *, full: bool = True, particles: int = 256, seed: int = 0):
        self.problem = problem
        self.tracks = list(tracks)
        self.full = bool(full)
        self.particles = int(particles)
        self.seed = int(seed)
        self.capture = capture_args(problem.capture)
        self._prey = [np.ascontiguousarray(t.prey, dtype=np.int64) for t in self.tracks]
        self._observed = [np.ascontiguousarray(t.observed(self.full), dtype=np.int64) for t in self.tracks]

    @property
    def transitions(self) -> int:
        return sum(len(t) - 1 for t in self.tracks)

    def per_track(self, model: PredatorModel, w: Any = None) -> tuple[np.ndarray, int]:
        """``(log-likelihood per track, transitions no particle explained)`` under ``model``.

        ``w``: the world's arrays for this model (its destination candidates and spawn cells are the
        world's; default the problem's).
        """
        k = kernels_for(model)
        w = self.problem.world.arrays() if w is None else w
        params = np.ascontiguousarray(model.params, dtype=np.float64)
        code, radius, los = self.capture
        n = self.particles
        states = np.zeros((n, model.state_size), dtype=np.int32)
        scratch = np.zeros_like(states)
        out = np.zeros(len(self.tracks), dtype=np.float64)
        missed = 0
        for i, (prey, observed) in enumerate(zip(self._prey, self._observed)):
            rng = stream(np.random.default_rng(np.random.SeedSequence([self.seed, i])))
            ll, m = k.track_loglik(w, params, prey, observed, self.full, n, 0.5, int(code), float(radius), bool(los),
                                   rng, states, scratch)
            out[i] = ll
            missed += int(m)
        return out, missed
