"""Fitting models to what was recorded: the predator's parameters from tracks (docs/fitting.md).

:func:`read_tracks` reads hexplan's logs, the lab's experiment files and plain CSV as
:class:`Track`\\ s of one arena; :func:`fit_predator` estimates the predator's parameters from them.
"""

from hexplan.fitting.fit import FitResult, fit_predator
from hexplan.fitting.tracks import Track, TrackWorld, read_tracks

__all__ = ["FitResult", "Track", "TrackWorld", "fit_predator", "read_tracks"]
