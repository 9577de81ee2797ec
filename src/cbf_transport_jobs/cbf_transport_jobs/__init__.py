"""Jobs and studies: the paper's scenario end to end, the results matrix, campaigns (cbf_sweep), the collision study, link faults, the plant comparison, live paths."""
