"""Teaching: the demos (`fosc-mj demo`), each a pair of runs and the figure that shows one point,
and `replay` (a run's video).
"""
