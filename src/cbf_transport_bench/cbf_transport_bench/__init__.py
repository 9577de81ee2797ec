"""Speed and smoke checks: where the time of a control step goes (cbf_bench), the floor of the layout, the cost of the 3D view, a message round trip."""
