"""Controllers for the floating oscillator: pure math on (t, x, reference), no mujoco import."""
