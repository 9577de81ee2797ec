"""A run as per-step arrays (from a bag or the in-process loop), its metrics, the figures, and the reports of recorded runs."""
