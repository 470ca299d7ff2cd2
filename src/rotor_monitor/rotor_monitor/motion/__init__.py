"""Motion analysis: series, Poincaré section, spectrum, 0-1 test and the window classifier."""
