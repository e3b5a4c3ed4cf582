"""What the paper reports (Espinosa, Wink, Lai, Dombeck, MacIver), for comparison: figures a result is
read against, never settings of a run.

Kept apart from the modules that use them so that a command's options can default to them without
importing numpy (``hexplan --help`` loads every command module).
"""

MICE_SURVIVAL = 0.86  # the mice's survival in the paper's arena (its Fig. 3a)
DEADLINE_MS = 150.0  # one cell at the mouse's 0.76 m/s: the real-time limit per decision (Fig. 3b)
PAPER_BRANCHES = {"tlppo": 100, "pomcp": 175_000}  # branches each needs for the mice's survival
