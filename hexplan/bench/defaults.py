"""The benchmarks' default settings, in a module that imports nothing: the commands read them when the
CLI starts (as option defaults), before any benchmark, and numpy, is loaded."""

#: The filters ``bench filters`` times.
DEFAULT_FILTERS = ("particle", "occupancy")

#: Particle counts of the comparison with the numpy reference (issue 14's sizes).
REFERENCE_SIZES = (1_000, 10_000, 100_000)

#: The smallest p-value of the permutation test (:func:`hexplan.bench.filters.permutation_tv`) that passes
#: as "same distribution".
P_MIN = 0.01

#: The branch budgets ``bench planners`` times.
DEFAULT_BUDGETS = "100,1000,10000"
