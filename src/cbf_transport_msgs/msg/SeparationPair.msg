# Separation D of section 4.1 between UAV i and UAV j (or UAV j and cable i).

uint8 CASE_UAV_UAV = 0       # |z_i - z_j| < w: horizontal distance between the UAVs minus s
uint8 CASE_CABLE_UAV = 1     # |z_i - z_j| >= w: horizontal distance from cable i at UAV j's height (p_i) to UAV j, minus s/2

uint32 i                     # 1-based index of the first UAV (the higher one for CASE_CABLE_UAV) [-]
uint32 j                     # 1-based index of the second UAV [-]
float64 distance             # D [m]; < 0 is a collision
uint8 kind                   # CASE_UAV_UAV or CASE_CABLE_UAV
