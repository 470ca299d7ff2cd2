"""Starting the nodes as a run does: the parameters file and the process supervisor."""
