# expect: quadrotor_config.obstacles[0][1]: expected a finite number within +-100, got 'one'
quadrotor_config:
  task_info:
    stabilization_goal: [0.0, 1.5, 1.0]
  init_state:
    init_x: -1.5
    init_y: -1.5
    init_z: 0.03
  gates:
    [ [0.0, 0.0, 0, 0, 0, 0, 0],
      [1.0, 1.0, 0, 0, 0, 1.57, 1] ]
  obstacles:
    [ [-1.0, one, 0, 0, 0, 0] ]
  constraints:
    - constraint_form: bounded_constraint
      constrained_variable: state
      active_dims: [0, 2, 4]
      upper_bounds: [2, 2, 2]
      lower_bounds: [-2, -2, -0.1]
