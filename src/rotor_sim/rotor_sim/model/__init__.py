"""The parameter table (typed, SI, validated), the presets and the dimensionless groups."""
