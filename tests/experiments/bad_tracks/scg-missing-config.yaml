# expect: quadrotor_config: missing required table
num_episodes: 1
