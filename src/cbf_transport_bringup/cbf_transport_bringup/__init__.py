"""Launcher, recorder, analysis, in-process reference run and benchmarks of cbf_transport."""
