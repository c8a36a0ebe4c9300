"""A twin of the user's rig: its log format, an excitation to play on it, and the fit.

- `rig_log`: what a rig records (time, command, counts), read and written as CSV, .mat, Parquet;
- `excitation`: an open-loop voltage whose parts make the parameters identifiable;
- `playback`: that voltage played on a scenario's engine plant, and any run logged as a rig would;
- `unknowns`: what a log can fix (one known mass or force; b2 + a2 as one sum);
- `fit`: multiple shooting over the MJCF, Levenberg-Marquardt, intervals;
- `report`: the table, the figure and the twin's scenario TOML.
"""
