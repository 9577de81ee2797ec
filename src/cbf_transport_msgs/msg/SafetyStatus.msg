# UAV i's conic-CBF safety filter at one control step.

uint8 QP_SOLVED = 0              # OSQP solved to the configured tolerance
uint8 QP_SOLVED_INACCURATE = 1   # OSQP returned "solved inaccurate"; the solution was checked and used
uint8 QP_INFEASIBLE_FALLBACK = 2 # the QP was infeasible; the documented fallback input was sent
uint8 QP_ERROR_FALLBACK = 3      # OSQP failed or returned a non-finite solution; fallback sent
uint8 QP_DISABLED = 4            # the CBF is switched off: the nominal input was sent
uint8 QP_SAFE_HOLD = 5           # inputs stale or invalid: the safe hold input was sent

std_msgs/Header header           # stamp: stamp of the plant state of this step; frame_id: "world"
uint32 uav_index                 # i, 1-based [-]
float64 barrier                  # h_i = q_i . e3 - cos(theta_c) [-]
float64 barrier_rate             # dh_i/dt = e3 . (omega_i x q_i) [1/s]
float64 constraint_margin        # b - a^T u~* of the HOCBF row (eq. 35) at the solution; >= 0 when the row holds [1/s^2]
float64 relaxation               # relaxation variable of the row in the robust QP (0 in the printed QP) [1/s^2]
bool constraint_active           # the row changed the nominal input (the QP's correction is non-zero) [-]
uint8 qp_status                  # one of the QP_* constants above
float64 solve_time               # wall time of the QP solve [s]
float64 correction               # |u~* - u~_nom|, the force the filter added [N]
