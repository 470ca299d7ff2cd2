"""The commands (`rotor-twin`, `rotor-monitor`): one module per command."""
