"""`fosc-mj tune`: gains searched with Optuna (docs/tuning.md).

- `space`: the search spaces (one per controller, declared on its registration);
- `objective`: what a trial scores and when it is infeasible, from the runs' metrics;
- `study`: the Optuna study (sampler, trial 0 = the shipped gains, worker processes);
- `storage`: where a study lives (RDB URL or journal file, checked as an output), its password hidden;
- `fragment`: the best gains as a scenario TOML fragment with its provenance;
- `figure`: the optimisation history.

Only `study` and `storage` import Optuna: the registry reads `space` without paying for it.
"""
