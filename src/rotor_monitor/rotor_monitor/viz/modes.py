"""Where the twin's Rerun stream goes (the monitor's ``rerun`` option, ``rotor-twin run --rerun``).

Its own module so that the node's options and the command line name the modes without importing
the Rerun SDK: ``save`` an .rrd file, ``serve`` on a port, ``connect`` to a viewer, ``spawn`` one,
or ``off``."""

MODES = ("spawn", "connect", "save", "serve", "off")
