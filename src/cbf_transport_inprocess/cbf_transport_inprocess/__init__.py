"""The in-process closed loop: the plant and the controllers of a scenario stepped in one process, in the graph's order, through the same code."""
