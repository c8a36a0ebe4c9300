"""Recording and figures: reads simulation buffers only, never steers a simulation."""
