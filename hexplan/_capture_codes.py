"""The capture rules' codes as kernels receive them: shared by :mod:`hexplan.rules` and its kernels
(:mod:`hexplan._rules_kernels`), so that neither imports the other's module for them."""

#: ``capture.rule: same-cell``: caught only on the prey's cell.
SAME_CELL = 0
#: ``capture.rule: radius``: caught within ``capture.radius`` cell spacings (and in sight if ``line_of_sight``).
RADIUS = 1
