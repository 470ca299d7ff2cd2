"""Linear analysis of the loop (bearing stiffness, stability, natural frequencies) and the dimensionless form."""
