"""Controllers: payload controller, force allocation, UAV cable controller, conic CBF QP (pure Python) and their nodes."""
