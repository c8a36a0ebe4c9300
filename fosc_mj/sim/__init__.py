"""The simulation: the control loop (Python reference and compiled), its result and metrics."""
