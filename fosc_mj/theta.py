"""The names of the parameter vector theta of eq. (5), in its order: per cart, the viscous damping
b (N s/m), the Coulomb level Ff (N) and the nominal lumped disturbance Delta_n (N). Controllers,
recordings, figures and tables all name theta's entries by these."""

THETA_NAMES = ("b1", "Ff1", "Delta1n", "b2", "Ff2", "Delta2n")
