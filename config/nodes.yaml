# ROS 2 parameters of the plant and controller nodes: the case study (config/case_study.yaml), for
#   ros2 run amb_plant plant --ros-args --params-file config/nodes.yaml   (and the same for controller)
# /** gives the physics keys to every node; each node's own settings follow under its name.
/**:
  ros__parameters:
    rotor:
      mass: 20.0                # m_r [kg]
      radius: 0.0445            # R_r [m]
      eccentricity: 2.0e-4      # e [m]
      unbalance_phase: 0.0      # phi [rad]
      speed: 1000.0             # Omega [rad/s]
      youngs_modulus: 2.1e11    # E_r [Pa]
      poisson_ratio: 0.3        # nu_r
      conductivity: 35.0        # K_r [W/m/K]
      diffusivity: 8.9e-6       # kappa_r [m^2/s]
    bearing:
      mass: 0.1                 # m_b [kg]
      radius: 0.045             # R_b [m]
      length: 0.010             # l_b [m]
      damping: 1.0e4            # c_b [N s/m]
      stiffness: 2.0e8          # k_b [N/m]
      youngs_modulus: 2.1e11    # E_b [Pa]
      poisson_ratio: 0.3        # nu_b
      conductivity: 35.0        # K_b [W/m/K]
      diffusivity: 8.9e-6       # kappa_b [m^2/s]
      clearance: 5.0e-4         # c_r [m]
      friction: 0.1             # mu
    amb:
      clearance: 8.0e-4         # c_m [m]
      # not given in the paper: chosen for k_s = 1 MN/m, k_v = 80 N/V, saturation 1 kN (docs/linearisation.md)
      k_m: 1.28e-6              # [N m^2/V^2]
      k_f: 1.28e-9              # [m^2/V^2]
      bias_voltage: 10.0        # V_0 [V]
    controller:
      # designed with amb_controller.design.design_pd for 1 MN/m and 1 kN s/m at 223.6 rad/s, 1-sample delay
      kp: 24796.5               # [V/m]
      ki: 1.0e5                 # [V/(m s)]
      kd: 18.251                # [V s/m]
      derivative_tau: 5.0e-5    # [s]
      integral_limit: 5.0       # [V]
      delay_samples: 1
    initial:                    # eq 8: just touching at (-c_r, 0), V = 0.2 m/s
      x_r: -5.0e-4              # x_r0 [m]
      y_r: 0.0                  # y_r0 [m]
      speed: 0.2                # V [m/s]
      beta_deg: 135.0           # beta [deg]: +135 is figure 3, -135 figure 2
    sim:
      duration: 0.6             # [s]
      rate_hz: 10000.0          # [Hz]
      substeps: 0               # 0 = automatic
      window: 0.1               # [s]
plant:
  ros__parameters:
    mode: lockstep            # lockstep | realtime | internal (read at start)
    command_timeout: 1.0      # [s] lockstep wait for the command answering a sample
    timeout_policy: hold      # hold | zero | stop when it is missing
    state_decimation: 0       # publish amb/state every N ticks (0: 1, in realtime 10)
    flash_decimation: 100     # publish amb/flash_temperature every N ticks in contact
controller:
  ros__parameters:
    mode: lockstep            # lockstep | realtime: the QoS matching the plant's mode (read at start)
    diagnostics_period: 1.0   # [s]
