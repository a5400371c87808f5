# Parameters every troupe member shares (Yanco & Stein): the learner's interval estimation and the
# behaviour's action time, e.g.
#   socbots troupe --ros-args --params-file troupe.yaml   # reaches every process of the troupe
#   socbots robot --id 1 --role leader --ros-args --params-file troupe.yaml
# Values here are the defaults (README, "Robot parameters"). `size` follows --size unless set here.
/**/learner:
  ros__parameters:
    use_sim_time: true
    z: 1.0
    prior: failure
    denominator: wilson
    ties: random
    leader_table: joint
/**/behaviour:
  ros__parameters:
    use_sim_time: true  # (the robots' default; not under /**, which would reach the simulator, the clock's owner)
    act_s: 2.0
