# The AER1217 course layout in safe-control-gym's competition YAML: the twin of aer1217.toml.
# Gate yaw here is safe-control-gym's (bars along (cos yaw, sin yaw)); aer1217.toml holds
# yaw + pi/2. `name` and `description` are gateplan's additions; safe-control-gym ignores them.
name: aer1217-course
description: "AER1217 course project: four tall gates, four poles with +-0.2 m position uncertainty"

num_episodes: 1
use_firmware: True
verbose: False

quadrotor_config:
  seed: 1337
  ctrl_freq: 30
  pyb_freq: 500
  episode_len_sec: 100
  gui: False
  quad_type: 3
  task: stabilization
  task_info:
    stabilization_goal: [-0.5, 2.0, 1.0]
    stabilization_goal_tolerance: 0.15

  init_state:
    init_x: -1.0
    init_x_dot: 0
    init_y: -3.0
    init_y_dot: 0
    init_z: 0.03
    init_z_dot: 0
    init_phi: 0
    init_theta: 0
    init_psi: 0
    init_p: 0
    init_q: 0
    init_r: 0

  gates:
    [   # x, y, z, r, p, yaw, type (0 = tall, 1 = low)
        [ 0.5, -2.5, 0, 0, 0, -1.57, 0],
        [ 2.0, -1.5, 0, 0, 0, 0,     0],
        [ 0.0,  0.2, 0, 0, 0, 1.57,  0],
        [-0.5,  1.5, 0, 0, 0, 0,     0]
    ]
  obstacles:
    [   # x, y, z, r, p, y
        [ 1.5, -2.5, 0, 0, 0, 0],
        [ 0.5, -1.0, 0, 0, 0, 0],
        [ 1.5,  0.0, 0, 0, 0, 0],
        [-1.0,  0.0, 0, 0, 0, 0]
    ]

  randomized_gates_and_obstacles: True
  gates_and_obstacles_randomization_info:
    gates:
      distrib: "uniform"
      low: -0.0
      high: 0.0
    obstacles:
      distrib: "uniform"
      low: -0.2
      high: 0.2

  constraints:
    - constraint_form: default_constraint
      constrained_variable: input
    - constraint_form: bounded_constraint
      constrained_variable: state
      active_dims: [0, 2, 4]   # x, y, z
      upper_bounds: [3.5, 3.5, 2.0]
      lower_bounds: [-3.5, -3.5, -0.1]   # z below the ground: read as 0
