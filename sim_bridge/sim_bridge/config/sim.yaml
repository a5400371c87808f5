# Parameters of the simulator node (/sim), with their defaults. Use a copy with your values:
#   socbots sim --ros-args --params-file sim.yaml
#   ros2 run sim_bridge sim --ros-args --params-file $(ros2 pkg prefix sim_bridge)/share/sim_bridge/config/sim.yaml
# An integer is fine for a float parameter (rtf: 2). Ranges and meanings: README, "Simulator parameters".
/sim:
  ros__parameters:
    robots: 4
    config: ""                # arena config JSON ("" = the built-in arena)
    seed: 0
    rtf: 1.0                  # 0 = as fast as possible; live: ros2 param set /sim rtf 5
    lockstep: false
    lockstep_instructor: false  # in lockstep, also wait for the instructor's /instructor/tick (socbots troupe sets it)
    lockstep_timeout_s: 1.0
    lockstep_resend_s: 0.25   # repeat a tick's bundle and fix to a robot that has not answered it this often (0 = never)
    startup_timeout_s: 30.0
    startup_subscribers: ""   # comma-separated topics that need a subscriber before the first tick
    watchdog_timeout_s: 0.5
    clock_rate_hz: 100.0
    world_rate_hz: 2.0
    ground_truth_rate_hz: 10.0
    mirror_rate_hz: 10.0      # ir/scan, battery, motor_current, gripper/force (each only while subscribed)
    answer_timeout_s: 5.0     # /diagnostics ERROR for a robot silent this long
    diagnostics_period_s: 1.0
    max_callbacks_per_tick: 0  # 0 = 4 per robot + 8
    duration_s: 0.0
    summary_file: ""          # write a JSON summary here on exit ("" = none)
