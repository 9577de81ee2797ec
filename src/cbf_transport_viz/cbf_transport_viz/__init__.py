"""The 3D view: marker frames of the team, the visualiser node, live Foxglove, the animation and marker bags of recorded runs."""
