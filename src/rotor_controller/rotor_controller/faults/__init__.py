"""Faults the test relay injects into the loop (answer delay and drops)."""
