# Parameters every foraging robot shares (/robot_<id>/behaviour and /robot_<id>/learner), e.g.
#   socbots robot --id 2 --ros-args --params-file forager.yaml
#   socbots run --ros-args --params-file forager.yaml        # reaches every robot of the run
# The `/**/behaviour` and `/**/learner` keys match those nodes in every robot's namespace. Every
# parameter, its default and range: README, "Robot parameters". Values here are the defaults.
/**/behaviour:
  ros__parameters:
    use_sim_time: true  # (the robots' default; not under /**, which would reach the simulator, the clock's owner)
    v_cruise: 0.22
    sigma_observe: 1.2
    sigma_interfere: 0.6
    radio_period_s: 1.0
    # interference that costs, in the basis behaviours (README, "Interference that costs"); off by default,
    # `socbots forage ... --preset interference` uses 0.3 and 1.5:
    ir_latency_s: 0.0     # reaction latency of the IR avoidance (R2: 8 top IR through the Behavior Language loop)
    avoid_commit_s: 0.0   # after an avoidance turn drive straight on this long: go round a stopped robot
/**/learner:
  ros__parameters:
    use_sim_time: true
    state_period_s: 1.0
    p_observed: 0.30
    p_untried: 0.30
    p_best: 0.35
    p_random: 0.05
    stability_window_s: 120.0
