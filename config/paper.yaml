# The scenario of section 5.1 of the paper ("Cooperative payload
# transportation ... conic control barrier functions"), read by cbf_transport_bringup.config.
# Every number of the paper is marked "paper"; everything else is ours and marked "ours".
# The paper gives NO gains, rates or limits: every gain below is ours (see the docstrings of
# cbf_transport_control/params.py for how each was chosen), the same in both variants.

run:
  duration: 20.0            # ours: plant seconds of one run (the sine has a 10 s period: two periods)
  min_duration: 5.0         # ours: a short run (CBF_MAX_DURATION) still ends with the payload on its path (the paper's start is more than 1 m off it until 2.3 s)
  record: true              # ours: write a rosbag of every topic
  storage: mcap             # ours: bag storage (mcap | sqlite3)
  flush_interval: 1.0       # ours: wall seconds between bag flushes
  discovery_timeout: 30.0   # ours: wall seconds allowed for the graph to connect
  window_start: 5.0         # ours: RMS/max tracking errors are taken after this plant time [s]

system:
  gravity: 9.81                          # paper: g [m/s^2]
  payload_mass: 1.8                      # paper: m_L [kg]
  payload_inertia: [0.078, 0.12, 0.15]   # paper: J_L = diag(...) [kg m^2]
  payload_size: [0.8, 0.6, 0.4]          # paper: box width, depth, height [m]
  uav_mass: 1.0                          # paper: m_i, every UAV [kg]
  cable_length: 1.0                      # paper: l_i, every cable [m]
  attachment_points:                     # paper: rho_i [m; body]
    - [0.4, 0.0, 0.2]
    - [-0.4, 0.3, 0.2]
    - [-0.4, -0.3, 0.2]
  uav_size: 0.2                          # paper: s, UAV size used by D [m]
  uav_thickness: 0.15                    # paper: w, UAV thickness used by D [m]
  cone_half_angle: 0.19634954084936207   # paper: theta_c = pi/16 [rad]

initial:
  position: [0.0, 0.0, 0.0]   # paper: x_L(0) = 0 [m]; R_L(0) = I, q_i(0) = e3, all velocities 0
  yaw: 0.0                    # paper: R_L(0) = I [rad]

disturbances:
  enabled: true     # paper: the disturbances of section 5.1 act on payload and UAVs
  profile: paper    # paper: Delta_xL, Delta_xi, Delta_RL as printed (Delta_RL a body-frame moment)
  scale: 1.0        # paper: 1 = as printed

simulator:
  control_rate: 200.0     # ours: control steps per second [Hz] (5 ms period)
  substeps: 5             # ours: RK4 steps per control period (1 ms)
  mode: lockstep          # ours: integrate a step once every UAV's command arrived
  command_timeout: 0.5    # ours: a UAV silent this long is stopped [s]
  max_thrust: 100.0       # ours: |u_i| above this is refused as implausible [N]
  status_period: 0.05     # ours: plant seconds between /plant/status messages (changes at once)

trajectory:
  type: paper_sine   # paper: x_L^d = [t, 2.5 sin(0.2 pi t), 0], yaw along the path, roll = pitch = 0
  start: paper       # paper: from rest into the moving reference; 'smooth' blends speed and yaw in (ours)
  blend_time: 4.0    # ours: duration of the smooth start [s] (used by start: smooth only)
  initial_yaw: 0.0   # ours: yaw the smooth start blends from [rad] (the payload's, R_L(0) = I)

controller:
  variant: robust          # ours: robust (default) | printed (the paper as written); picks the switches below
  payload_gains:           # ours (not the paper's): PD of eqs. (12)-(13)
    k_x: 6.0               #   [1/s^2] x m_L: 2.4 rad/s
    k_v: 5.0               #   [1/s]   x m_L: damping 1.0
    k_R: 1.5               #   [N m]   attitude
    k_Omega: 0.8           #   [N m s] angular velocity
  cable_gains:             # ours (not the paper's): eq. (23), cable loop 5.5 rad/s, damping 0.91
    k_q: 30.0              #   [1/s^2]
    k_omega: 10.0          #   [1/s]
  payload_limits:          # ours, robust variant only: bounded-input form of the PD (large errors only)
    approach_accel: 0.25   #   [m/s^2] deceleration the approach to a far reference plans with
    max_approach_speed: 2.0  # [m/s] fastest approach to the reference
    accel_fraction: 1.0    #   horizontal demand capped at this fraction of g tan(theta_a)
    min_fraction: 0.3      #   feedback share kept when the path alone uses the cap
  estimators:              # ours (not the paper's): eqs. (25)-(27), placed poles (see params.py)
    enabled: true
    gamma_xL: 6.0          #   eq. (25)
    gamma_RL: 1.0          #   eq. (26)
    gamma_xi: 4.0          #   eq. (27)
    c_x: 2.0               #   [1/s]
    c_R: 2.0               #   [1/s]
    c_q: 2.0               #   [1/s]
    max_xL: 1.5            #   [N]   clamp of the robust variant
    max_RL: 1.0            #   [N m] clamp of the robust variant
    max_xi: 0.75           #   [N]   clamp of the robust variant (delta = 0.5)
  split:                   # ours: force allocation
    mode: min_norm         #   min_norm: eq. (17), the design (the UAVs' CBF keeps the cones);
                           #   constrained: a central layer keeping mu_i^d in the cone, T >= T_min
    cone_margin: 0.02      #   [rad] desired cable directions kept this far inside theta_c
    facets: 16             #   faces of the polyhedral inner cone
    tension_min: 2.0       #   [N] T_min, floor of e3 . mu_i^d
    moment_weight: 4.0     #   [1/m^2] moment error weight against force error
    regularization: 1.0e-4 #   epsilon of the split QP
    solver: active_set     #   active_set (exact) | osqp
  cbf:
    enabled: true          # the conic CBF filter on (--no-cbf switches it off)
    alpha: 6.0             # ours: HOCBF gain alpha [1/s] (paper gives none)
    beta: 6.0              # ours: HOCBF gain beta [1/s]
    delta: 0.5             # paper: bound on |Delta_xi| [N]
    relaxation_weight: 1.0e+4  # ours: quadratic cost of the row's slack (robust)
    relaxation_linear: 100.0   # ours: linear cost of the row's slack (robust)
    tilt_horizon: 0.15     # ours: tau [s] of the robust tilt barrier
    tilt_rate: 6.0         # ours: gamma [1/s] of the robust tilt barrier
  thrust_limits:           # ours: per-axis limits of the total thrust (robust variant)
    xy_max: 20.0           #   [N]
    z_min: 0.0             #   [N]
    z_max: 45.0            #   [N]
  qd_filter:               # ours: differentiator of q_i^d
    bandwidth: 60.0        #   [rad/s] (third-order, lag 3/w = 50 ms)
    damping: 1.0
  qp:                      # ours: OSQP settings
    eps_abs: 1.0e-9
    eps_rel: 1.0e-9
    max_iter: 4000
    skip_when_feasible: true
