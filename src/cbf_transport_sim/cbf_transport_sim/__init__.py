"""The plant: payload-and-cable dynamics (pure Python) and the simulator node."""
