"""Studies built on runs: scenarios and presets, the runner, comparisons, sweeps, demos, the bench."""
