# Copy of utiasDSL/safe-control-gym competition/level3.yaml (IROS 2022, commit 05312d86), every
# key and value as published; their comments shortened. A test fixture.
num_episodes: 2000
use_firmware: True
verbose: False

quadrotor_config:
  seed: 1339
  reseed_on_reset: False
  gui: False
  camera_view: [5, -40, -40, 0.5, -1, 0.5]

  ctrl_freq: 30
  pyb_freq: 500
  episode_len_sec: 33

  done_on_violation: False
  done_on_completion: True
  done_on_collision: False
  cost: competition

  task: stabilization
  task_info:
    stabilization_goal: [-0.5, 2.9, 0.75]
    stabilization_goal_tolerance: 0.15

  init_state:
    init_x: -0.9
    init_x_dot: 0
    init_y: -2.9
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
    [  # x, y, z, r, p, y, type (0: `tall` obstacle, 1: `low` obstacle)
      [0.5, -2.5, 0, 0, 0, -1.57, 0],
      [2, -1.5, 0, 0, 0, 0, 1],
      [0, 0.2, 0, 0, 0, 1.57, 1],
      [-0.5, 1.5, 0, 0, 0, 0, 0]
    ]
  obstacles:
    [  # x, y, z, r, p, y
      [1.5, -2.5, 0, 0, 0, 0],
      [0.5, -1, 0, 0, 0, 0],
      [1.5, 0, 0, 0, 0, 0],
      [-1, 0, 0, 0, 0, 0]
    ]

  randomized_init: True
  init_state_randomization_info:
    init_x:
      distrib: "uniform"
      low: -0.1
      high: 0.1
    init_y:
      distrib: "uniform"
      low: -0.1
      high: 0.1
    init_z:
      distrib: "uniform"
      low: 0.0
      high: 0.02
    init_phi:
      distrib: "uniform"
      low: -0.1
      high: 0.1
    init_theta:
      distrib: "uniform"
      low: -0.1
      high: 0.1
    init_psi:
      distrib: "uniform"
      low: -0.1
      high: 0.1

  randomized_inertial_prop: True
  inertial_prop_randomization_info:
    M:
      distrib: "uniform"
      low: -0.01
      high: 0.01
    Ixx:
      distrib: "uniform"
      low: -0.000001
      high: 0.000001
    Iyy:
      distrib: "uniform"
      low: -0.000001
      high: 0.000001
    Izz:
      distrib: "uniform"
      low: -0.000001
      high: 0.000001

  randomized_gates_and_obstacles: True
  gates_and_obstacles_randomization_info:
    gates:
      distrib: "uniform"
      low: -0.15
      high: 0.15
    obstacles:
      distrib: "uniform"
      low: -0.15
      high: 0.15

  constraints:
    - constraint_form: default_constraint
      constrained_variable: input
    - constraint_form: bounded_constraint
      constrained_variable: state
      active_dims: [0, 2, 4]
      upper_bounds:
      - 3
      - 3
      - 2
      lower_bounds:
      - -3
      - -3
      - -0.1

  disturbances:
    action:
      - disturbance_func: white_noise
        std: 0.001
    dynamics:
      - disturbance_func: uniform
        low: [-0.1, -0.1, -0.1]
        high: [0.1, 0.1, 0.1]

  quad_type: 3
  info_in_reset: True
  normalized_rl_action_space: False
  done_on_out_of_bound: False
