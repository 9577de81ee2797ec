# One polynomial segment of a PathSegments path, in x, y, z and yaw:
#   p(s) = c[0] + c[1] s + c[2] s^2 + ...,   s = seconds since the segment's start, 0 <= s <= duration
# (increasing powers, as mav_planning_msgs/PolynomialSegment4D and a Crazyflie's poly4d). Each
# axis has 1 to 16 coefficients; the axes of one segment may differ in number.

float64 duration     # length of the segment [s], > 0
float64[] x          # coefficients of x [m; world]
float64[] y          # coefficients of y [m; world]
float64[] z          # coefficients of z [m; world], e3 up
float64[] yaw        # coefficients of the yaw psi [rad] (R^d = rot_z(psi))
