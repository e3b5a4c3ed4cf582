"""Scoring recorded trajectories against planners, and measuring their behaviour (docs/scoring.md).

:func:`score_tracks` replays what the prey saw through a planner's belief and asks the planner, at
every step, for its distribution over the moves: the log-likelihood of the moves taken says how well
that planner (at that budget) explains the trajectory; :func:`compare` ranks several on the same tracks.
"""

from hexplan.scoring.score import ScoreResult, TrackScore, compare, markdown_table, score_tracks

__all__ = ["ScoreResult", "TrackScore", "compare", "markdown_table", "score_tracks"]
