"""Parameter sweeps: bifurcation, reference labels, dense orbits, window classes, figures."""
