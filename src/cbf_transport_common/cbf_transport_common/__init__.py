"""Shared pure-Python pieces of cbf_transport: geometry on SO(3) and S^2, system parameters, configuration schema, separations D, message conversions."""
