"""Launching the node graph of a scenario: the nodes as processes, the recorder, progress, the end-of-run report, the real-time preflight."""
