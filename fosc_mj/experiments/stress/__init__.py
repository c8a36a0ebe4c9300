"""`fosc-mj stress`: grids or Monte-Carlo draws over effect magnitudes and parameter perturbations,
for several controllers, in parallel over the machine's cores.

An axis is `SECTION.KEY=RANGE`: SECTION is an effect name (`motor_lag.time_constant_s=0.001:0.05`),
`mismatch` (`mismatch.spring_stiffness_n_per_m=0.5:2`, a factor on the engine's plant), `engine`
(`engine.timestep_s`, `engine.noslip_iterations`, `engine.integrator=euler,implicitfast,rk4`) or
`scenario.control_period_s` (the ZOH period; the timestep is made to divide it) or `sensing`
(`sensing.resolution_m=11e-6:91e-6`, `sensing.estimator=difference,kalman`: `sensing_axes`). RANGE is
`LOW:HIGH` (uniform draws, `--samples` of them) or `A,B,C` (a grid). Draws come from `--seed` in
the parent process, so a sweep's table is the same whatever the worker count or backend. A run
that diverges or raises is a row saying so; it never stops the sweep.

Backends: "process" (a process pool over this machine's cores) or "ray" (a Ray cluster: a local
one by default, `address` for a running one; the `fosc-mj[ray]` extra). Tables: CSV or Parquet,
chosen by the file's suffix; each axis also gets its own numeric column. Rows are `Row` records
(typed) until `write_table` writes them; `read_rows` reads a table back for `--resume` and keeps
only rows that are runs of the same sweep.

- `axes`: the axis grammar, the points, the scenario at a point (`sensing_axes`: the `sensing.` axes);
- `jobs`: the sweep's runs, on the parallel map (`fosc_mj.experiments.parallel`);
- `table`: `Row` and the CSV/Parquet table (written, resumed);
- `summary`: the summary lines, the figures, the worst runs' recordings;
- `doubling`: `--doubling`, where each effect doubles the nominal e_F.

Sizes are bounded before any work: `MAX_RUNS` runs (points x controllers), `MAX_WORKERS` workers,
resumed tables of at most `MAX_TABLE_BYTES` and one row per run. A local Ray cluster listens on
127.0.0.1 only, with token authentication and no dashboard (`fosc_mj.experiments.ray_cluster`).
"""

from fosc_mj.experiments.parallel import MAX_WORKERS
from fosc_mj.experiments.ray_cluster import untrusted_cluster_warning
from fosc_mj.experiments.stress.axes import DEFAULT_AXES, MAX_RUNS, SETTINGS, Axis, parse_axis, plan, scenario_at
from fosc_mj.experiments.stress.doubling import DOUBLING_AXES, doubling_sweep, doubling_table
from fosc_mj.experiments.stress.jobs import run_jobs, sweep
from fosc_mj.experiments.stress.summary import summary_figures, summary_lines, worst_recordings
from fosc_mj.experiments.stress.table import FAILED_METRICS, FIELDS, Row, TableWriter, read_rows, write_table

__all__ = [
    "DEFAULT_AXES",
    "DOUBLING_AXES",
    "FAILED_METRICS",
    "FIELDS",
    "MAX_RUNS",
    "MAX_WORKERS",
    "SETTINGS",
    "Axis",
    "Row",
    "TableWriter",
    "doubling_sweep",
    "doubling_table",
    "parse_axis",
    "plan",
    "read_rows",
    "run_jobs",
    "scenario_at",
    "summary_figures",
    "summary_lines",
    "sweep",
    "untrusted_cluster_warning",
    "worst_recordings",
    "write_table",
]
