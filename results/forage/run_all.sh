#!/usr/bin/env bash
# The exact commands that produced results/forage/ (run from the repository root, with .venv/bin on PATH).
# Nothing else writes here: every forage command writes to runs/ unless it is given --out.
set -euo pipefail
R=results/forage
mkdir -p $R/variant_preset_stop7 $R/sweep $R/sweep_premise_region $R/sweep_premise_mechanisms $R/sweep_premise_combinations $R/variant_best_premise
# the premise, rule by rule: the desired policy against each one-rule swap, 10 paired seeds of 10 minutes
nice -n 10 socbots forage ablate --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-ablate --out $R --json > $R/ablate_stdout.json
# the learning premise: mean reinforcement per social choice when every behaviour is chosen at random
nice -n 10 socbots forage signals --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R --json > $R/signals_stdout.json
# the physical premise: what each choice does to the two robots that meet (random choices, the same trials' seeds)
nice -n 10 socbots forage encounters --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-encounters --out $R --json > $R/encounters_stdout.json
nice -n 10 socbots forage encounters --preset stop7 --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-encounters --out $R/variant_preset_stop7 --json > $R/variant_preset_stop7/encounters_stdout.json
# the physical premise in its simplest form: two robots alone whose paths cross, both going on against one
# yielding, per crossing angle and sideways offset (5 seeds a cell), for the default and both presets
nice -n 10 socbots forage crossings --seeds 5 --seed 0 --workers 2 --cache runs/cache/forage-crossings --out $R --json > $R/crossings_stdout.json
nice -n 10 socbots forage crossings --preset stop7 --seeds 5 --seed 0 --workers 2 --cache runs/cache/forage-crossings --out $R/variant_preset_stop7 --json > $R/variant_preset_stop7/crossings_stdout.json
mkdir -p $R/variant_preset_interference
nice -n 10 socbots forage crossings --preset interference --seeds 5 --seed 0 --workers 2 --cache runs/cache/forage-crossings --out $R/variant_preset_interference --json > $R/variant_preset_interference/crossings_stdout.json
# the premise one decision at a time: at onsets of each condition on the desired policy's main line, the whole
# system copied and each behaviour taken from that same state (20 onsets per condition and trial, 20 s windows)
nice -n 10 socbots forage branches --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-branches --out $R --json > $R/branches_stdout.json
nice -n 10 socbots forage branches --preset interference --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-branches --out $R/variant_preset_interference --json > $R/variant_preset_interference/branches_stdout.json
# does a longer vicarious after-window (a credit-only reading: trajectories unchanged) pass on the peer's gain?
mkdir -p $R/variant_vicarious_after_20
nice -n 10 socbots forage branches --conditions too_near_moving --set forage.vicarious_after_s=20 --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-branches --out $R/variant_vicarious_after_20 --json > $R/variant_vicarious_after_20/branches_stdout.json
# one V per net signal a peer's beacon reports (forage.vicarious_per "signal", a credit-only reading: trajectories
# unchanged) instead of one per beacon: the learning premise, and the branches too near a moving agent
mkdir -p $R/variant_vicarious_per_signal
nice -n 10 socbots forage signals --set forage.vicarious_per='"signal"' --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/variant_vicarious_per_signal --json > $R/variant_vicarious_per_signal/signals_stdout.json
nice -n 10 socbots forage branches --conditions too_near_moving --set forage.vicarious_per='"signal"' --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-branches --out $R/variant_vicarious_per_signal --json > $R/variant_vicarious_per_signal/branches_stdout.json
# direct credit to the most recently active social behaviour until the next one is chosen, with no time limit (the
# paper's words; forage.credit_window_s 1e6 s; the episode's report then goes out by radio later, so trajectories
# change too): the learning premise, and the branches too near a moving agent
mkdir -p $R/variant_credit_until_next
nice -n 10 socbots forage signals --set forage.credit_window_s=1e6 --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/variant_credit_until_next --json > $R/variant_credit_until_next/signals_stdout.json
nice -n 10 socbots forage branches --conditions too_near_moving --set forage.credit_window_s=1e6 --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-branches --out $R/variant_credit_until_next --json > $R/variant_credit_until_next/branches_stdout.json
# the same with store's two credit channels off (store then moves and is paid as proceed is)
mkdir -p $R/variant_credit_until_next_store_no_credit
nice -n 10 socbots forage signals --set forage.credit_window_s=1e6 --set forage.info_credit=false --set forage.imitation_credit=false --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/variant_credit_until_next_store_no_credit --json > $R/variant_credit_until_next_store_no_credit/signals_stdout.json
nice -n 10 socbots forage branches --conditions too_near_moving --set forage.credit_window_s=1e6 --set forage.info_credit=false --set forage.imitation_credit=false --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-branches --out $R/variant_credit_until_next_store_no_credit --json > $R/variant_credit_until_next_store_no_credit/branches_stdout.json
# its learning premise once more on 12 other trials (seed 200), and its learning
mkdir -p $R/variant_credit_until_next_store_no_credit_seed200
nice -n 10 socbots forage signals --set forage.credit_window_s=1e6 --set forage.info_credit=false --set forage.imitation_credit=false --trials 12 --minutes 20 --seed 200 --workers 2 --cache runs/cache/forage-signals --out $R/variant_credit_until_next_store_no_credit_seed200 --json > $R/variant_credit_until_next_store_no_credit_seed200/signals_stdout.json
nice -n 10 socbots forage learn --set forage.credit_window_s=1e6 --set forage.info_credit=false --set forage.imitation_credit=false --reinforcement A_dov --trials 10 --minutes 30 --seed 0 --workers 2 --out $R/variant_credit_until_next_store_no_credit --json > $R/variant_credit_until_next_store_no_credit/learn_stdout.json
# a yielder that is bumped backs off (yield_bump_reflex; off by default): the rule it bears on, too near a moving agent
mkdir -p $R/variant_yield_bump_reflex
nice -n 10 socbots forage ablate --conditions too_near_moving --set forage.yield_bump_reflex=true --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-ablate --out $R/variant_yield_bump_reflex --json > $R/variant_yield_bump_reflex/ablate_stdout.json
# a second progress estimator for interference (forage.interference_progress, off by default): inside sigma_interfere,
# getting clear of the nearest peer is progress and closing in regress ("strict": not getting clear is regress too);
# the learning premise and the learning with each reading
mkdir -p $R/variant_interference_progress_signed $R/variant_interference_progress_strict
nice -n 10 socbots forage signals --set forage.interference_progress='"signed"' --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/variant_interference_progress_signed --json > $R/variant_interference_progress_signed/signals_stdout.json
nice -n 10 socbots forage learn --set forage.interference_progress='"signed"' --reinforcement A_dov --trials 10 --minutes 30 --seed 0 --workers 2 --out $R/variant_interference_progress_signed --json > $R/variant_interference_progress_signed/learn_stdout.json
nice -n 10 socbots forage signals --set forage.interference_progress='"strict"' --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/variant_interference_progress_strict --json > $R/variant_interference_progress_strict/signals_stdout.json
nice -n 10 socbots forage learn --set forage.interference_progress='"strict"' --reinforcement A_dov --trials 10 --minutes 30 --seed 0 --workers 2 --out $R/variant_interference_progress_strict --json > $R/variant_interference_progress_strict/learn_stdout.json
# a peer's radio position carried on at its radio velocity between packets (forage.peer_extrapolate, off by default):
# the too-near condition, which comes within a second of the knocks it could prevent, fires earlier for robots that
# close in; the premise rule by rule, the branches of the rule it bears on (too near a moving agent), the learning
# premise, the learning (A_dov) and the control experiment
mkdir -p $R/variant_peer_extrapolate
nice -n 10 socbots forage ablate --set forage.peer_extrapolate=true --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-ablate --out $R/variant_peer_extrapolate --json > $R/variant_peer_extrapolate/ablate_stdout.json
nice -n 10 socbots forage branches --conditions too_near_moving --set forage.peer_extrapolate=true --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-branches --out $R/variant_peer_extrapolate --json > $R/variant_peer_extrapolate/branches_stdout.json
nice -n 10 socbots forage signals --set forage.peer_extrapolate=true --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/variant_peer_extrapolate --json > $R/variant_peer_extrapolate/signals_stdout.json
nice -n 10 socbots forage learn --set forage.peer_extrapolate=true --reinforcement A_dov --trials 10 --minutes 30 --seed 0 --workers 2 --out $R/variant_peer_extrapolate --json > $R/variant_peer_extrapolate/learn_stdout.json
nice -n 10 socbots forage control --set forage.peer_extrapolate=true --seeds 10 --minutes 30 --seed 0 --workers 2 --out $R/variant_peer_extrapolate --json > $R/variant_peer_extrapolate/control_stdout.json
# both together: the interference mechanisms of the basis behaviours (preset interference) and the extrapolated
# peer positions; the premise rule by rule, the branches too near a moving agent, the learning premise, the learning
# (A_dov) and the control experiment
mkdir -p $R/variant_interference_extrapolate
nice -n 10 socbots forage ablate --preset interference --set forage.peer_extrapolate=true --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-ablate --out $R/variant_interference_extrapolate --json > $R/variant_interference_extrapolate/ablate_stdout.json
nice -n 10 socbots forage branches --conditions too_near_moving --preset interference --set forage.peer_extrapolate=true --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-branches --out $R/variant_interference_extrapolate --json > $R/variant_interference_extrapolate/branches_stdout.json
nice -n 10 socbots forage signals --preset interference --set forage.peer_extrapolate=true --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/variant_interference_extrapolate --json > $R/variant_interference_extrapolate/signals_stdout.json
nice -n 10 socbots forage learn --preset interference --set forage.peer_extrapolate=true --reinforcement A_dov --trials 10 --minutes 30 --seed 0 --workers 2 --out $R/variant_interference_extrapolate --json > $R/variant_interference_extrapolate/learn_stdout.json
nice -n 10 socbots forage control --preset interference --set forage.peer_extrapolate=true --seeds 10 --minutes 30 --seed 0 --workers 2 --out $R/variant_interference_extrapolate --json > $R/variant_interference_extrapolate/control_stdout.json
# Fig. 4: A_d, A_do and A_dov, 10 trials of 30 simulated minutes each
nice -n 10 socbots forage learn --reinforcement all --trials 10 --minutes 30 --seed 0 --workers 2 --out $R --json > $R/learn_stdout.json
# the control experiment on the paper's measure (first deliveries, censored), 10 paired seeds
nice -n 10 socbots forage control --seeds 10 --minutes 30 --seed 0 --workers 2 --out $R --json > $R/control_stdout.json
# today's reading before the social-incentive work, kept as the named preset stop7, beside the new default
nice -n 10 socbots forage learn --preset stop7 --reinforcement all --trials 10 --minutes 30 --seed 0 --workers 2 --out $R/variant_preset_stop7 --json > $R/variant_preset_stop7/learn_stdout.json
nice -n 10 socbots forage control --preset stop7 --seeds 10 --minutes 30 --seed 0 --workers 2 --out $R/variant_preset_stop7 --json > $R/variant_preset_stop7/control_stdout.json
# the interference mechanisms of the basis behaviours switched on (preset interference: IR reaction latency 0.3 s,
# committed avoidance 1.5 s): the premise, the learning premise and Fig. 4, beside the default
mkdir -p $R/variant_preset_interference
nice -n 10 socbots forage ablate --preset interference --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-ablate --out $R/variant_preset_interference --json > $R/variant_preset_interference/ablate_stdout.json
nice -n 10 socbots forage signals --preset interference --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/variant_preset_interference --json > $R/variant_preset_interference/signals_stdout.json
nice -n 10 socbots forage encounters --preset interference --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-encounters --out $R/variant_preset_interference --json > $R/variant_preset_interference/encounters_stdout.json
nice -n 10 socbots forage learn --preset interference --reinforcement all --trials 10 --minutes 30 --seed 0 --workers 2 --out $R/variant_preset_interference --json > $R/variant_preset_interference/learn_stdout.json
# the sensitivity study: each open magnitude at half and double its default (A_dov, 2 trials each)
nice -n 10 socbots forage sweep --grid region --functions A_dov --trials 2 --minutes 30 --seed 0 --workers 2 --cache runs/cache/forage-sweep --out $R/sweep --json > $R/sweep/sweep_stdout.json
# the learning premise across the open choices (as forage signals, per variant): each open magnitude at half and
# double its default, then the other open choices one at a time; the default rows are the signals trials above
nice -n 10 socbots forage sweep --grid region --measure signals --functions A_dov --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/sweep_premise_region --json > $R/sweep_premise_region/sweep_stdout.json
nice -n 10 socbots forage sweep --grid mechanisms --measure signals --functions A_dov --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/sweep_premise_mechanisms --json > $R/sweep_premise_mechanisms/sweep_stdout.json
nice -n 10 socbots forage sweep --grid combinations --measure signals --functions A_dov --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/sweep_premise_combinations --json > $R/sweep_premise_combinations/sweep_stdout.json
# the learning premise under the R2's imperfect hardware, one imperfection at a time (IR dropout and noise, radio
# loss and latency, position-fix noise, wheel slip, slippery bodies, social conditions at dusk, all the noise at once)
mkdir -p $R/sweep_premise_hardware
nice -n 10 socbots forage sweep --grid hardware --measure signals --functions A_dov --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/sweep_premise_hardware --json > $R/sweep_premise_hardware/sweep_stdout.json
# the physical premise in two-robot crossings across the same grids (3 seeds a crossing; learner-only variants repeat
# the default's runs)
mkdir -p $R/sweep_crossings_region $R/sweep_crossings_mechanisms $R/sweep_crossings_hardware
nice -n 10 socbots forage sweep --grid region --measure crossings --trials 3 --seed 0 --workers 2 --cache runs/cache/forage-crossings --out $R/sweep_crossings_region --json > $R/sweep_crossings_region/sweep_stdout.json
nice -n 10 socbots forage sweep --grid mechanisms --measure crossings --trials 3 --seed 0 --workers 2 --cache runs/cache/forage-crossings --out $R/sweep_crossings_mechanisms --json > $R/sweep_crossings_mechanisms/sweep_stdout.json
nice -n 10 socbots forage sweep --grid hardware --measure crossings --trials 3 --seed 0 --workers 2 --cache runs/cache/forage-crossings --out $R/sweep_crossings_hardware --json > $R/sweep_crossings_hardware/sweep_stdout.json
# costlier collisions (a longer bump back-off, bases that grip; with and without the IR latency): the learning
# premise, and the physical premise in the two-robot crossings
mkdir -p $R/sweep_premise_collisions $R/sweep_crossings_collisions
nice -n 10 socbots forage sweep --grid collisions --measure signals --functions A_dov --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/sweep_premise_collisions --json > $R/sweep_premise_collisions/sweep_stdout.json
nice -n 10 socbots forage sweep --grid collisions --measure crossings --trials 3 --seed 0 --workers 2 --cache runs/cache/forage-crossings --out $R/sweep_crossings_collisions --json > $R/sweep_crossings_collisions/sweep_stdout.json
# every pair of the world settings whose premise came nearest (5 of 6 conditions under some magnitudes)
mkdir -p $R/sweep_premise_near_misses
nice -n 10 socbots forage sweep --grid near_misses --measure signals --functions A_dov --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/sweep_premise_near_misses --json > $R/sweep_premise_near_misses/sweep_stdout.json
# a jam the R2's avoidance cannot resolve (a what-if: two bases that push into each other lock for 10-90 s): the
# learning premise, the physical premise in the two-robot crossings, and each rule's payoff to the group with 30 s jams
mkdir -p $R/sweep_premise_jams $R/sweep_crossings_jams $R/variant_jam_30
nice -n 10 socbots forage sweep --grid jams --measure signals --functions A_dov --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/sweep_premise_jams --json > $R/sweep_premise_jams/sweep_stdout.json
nice -n 10 socbots forage sweep --grid jams --measure crossings --trials 3 --seed 0 --workers 2 --cache runs/cache/forage-crossings --out $R/sweep_crossings_jams --json > $R/sweep_crossings_jams/sweep_stdout.json
nice -n 10 socbots forage ablate --set config.robot.jam_s=30 --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-ablate --out $R/variant_jam_30 --json > $R/variant_jam_30/ablate_stdout.json
# ... and the yield rule alone with 90 s jams
mkdir -p $R/variant_jam_90
nice -n 10 socbots forage ablate --conditions too_near_moving --set config.robot.jam_s=90 --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-ablate --out $R/variant_jam_90 --json > $R/variant_jam_90/ablate_stdout.json
# ... the same decision taken four ways from one state with 90 s jams (does the learner's cell carry the group's gain?),
# with the 10 s credit window and with credit until the next choice
mkdir -p $R/variant_jam_90_credit_until_next
nice -n 10 socbots forage branches --conditions too_near_moving --set config.robot.jam_s=90 --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-branches --out $R/variant_jam_90 --json > $R/variant_jam_90/branches_stdout.json
nice -n 10 socbots forage branches --conditions too_near_moving --set config.robot.jam_s=90 --set forage.credit_window_s=1e6 --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-branches --out $R/variant_jam_90_credit_until_next --json > $R/variant_jam_90_credit_until_next/branches_stdout.json
# nested condition ranges (forage.condition_ranges "nested": within sigma_interfere is within sigma_observe too, so a
# peer that leaves sigma_interfere fires nothing and a yield's episode runs on past the stop): the learning premise,
# and the yield decision four ways from one state
mkdir -p $R/variant_condition_ranges_nested
nice -n 10 socbots forage signals --set forage.condition_ranges='"nested"' --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/variant_condition_ranges_nested --json > $R/variant_condition_ranges_nested/signals_stdout.json
nice -n 10 socbots forage branches --conditions too_near_moving --set forage.condition_ranges='"nested"' --seeds 10 --minutes 10 --seed 0 --workers 2 --cache runs/cache/forage-branches --out $R/variant_condition_ranges_nested --json > $R/variant_condition_ranges_nested/branches_stdout.json
# ... and what a choice too near a moving agent does to the two robots that meet, with 30 s jams, without and with the
# interference preset
mkdir -p $R/variant_interference_jam_30
nice -n 10 socbots forage encounters --set config.robot.jam_s=30 --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-encounters --out $R/variant_jam_30 --json > $R/variant_jam_30/encounters_stdout.json
nice -n 10 socbots forage encounters --preset interference --set config.robot.jam_s=30 --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-encounters --out $R/variant_interference_jam_30 --json > $R/variant_interference_jam_30/encounters_stdout.json
# the variant the three premise sweeps ranked highest (the most conditions where the desired behaviour earns the most)
# before position fixes rounded their heading (fix_yaw), run through the learning
nice -n 10 socbots forage learn --reinforcement A_dov --trials 10 --minutes 30 --seed 0 --workers 2 --set learner.w=-20 --set forage.yield_max_s=2.5 --set forage.imitation_credit=false --set config.arena.width=3.0 --set config.arena.height=2.4 --set 'config.pucks.cluster_center=[2.33,1.73]' --set config.pucks.cluster_radius=0.3 --set 'config.positioning.stations=[[0.0,-0.3],[3.0,-0.3]]' --out $R/variant_best_premise --json > $R/variant_best_premise/learn_stdout.json
# the three variants the premise sweeps rank highest since fix_yaw (3 of 6 conditions each), run through the learning
mkdir -p $R/variant_top_premise_1 $R/variant_top_premise_2 $R/variant_top_premise_3
nice -n 10 socbots forage learn --reinforcement A_dov --trials 10 --minutes 30 --seed 0 --workers 2 --set forage.info_credit=false --out $R/variant_top_premise_1 --json > $R/variant_top_premise_1/learn_stdout.json
nice -n 10 socbots forage learn --reinforcement A_dov --trials 10 --minutes 30 --seed 0 --workers 2 --set forage.store_records='"heard"' --set forage.progress_eps_m=0.1 --set forage.sigma_interfere=0.3 --set forage.imitation_credit=false --out $R/variant_top_premise_2 --json > $R/variant_top_premise_2/learn_stdout.json
nice -n 10 socbots forage learn --reinforcement A_dov --trials 10 --minutes 30 --seed 0 --workers 2 --set learner.m=5 --set forage.yield_until='"interfere"' --out $R/variant_top_premise_3 --json > $R/variant_top_premise_3/learn_stdout.json
# store without its two credit channels (forage.info_credit and forage.imitation_credit off): near and too near a
# stopped agent, where store and proceed move a robot alike, does anything then tell them apart? (the premise, and
# the learning)
mkdir -p $R/variant_store_no_credit
nice -n 10 socbots forage signals --set forage.info_credit=false --set forage.imitation_credit=false --trials 6 --minutes 20 --seed 100 --workers 2 --cache runs/cache/forage-signals --out $R/variant_store_no_credit --json > $R/variant_store_no_credit/signals_stdout.json
nice -n 10 socbots forage learn --set forage.info_credit=false --set forage.imitation_credit=false --reinforcement A_dov --trials 10 --minutes 30 --seed 0 --workers 2 --out $R/variant_store_no_credit --json > $R/variant_store_no_credit/learn_stdout.json
# the control experiment over 40 paired seeds: with every rule removed from the social policy and added alone to
# greedy foraging (--rule-effects), and for the stop7 reading
mkdir -p $R/control_40_seeds $R/variant_preset_stop7/control_40_seeds
nice -n 10 socbots forage control --seeds 40 --minutes 30 --seed 0 --workers 2 --rule-effects --out $R/control_40_seeds --json > $R/control_40_seeds/control_stdout.json
nice -n 10 socbots forage control --preset stop7 --seeds 40 --minutes 30 --seed 0 --workers 2 --out $R/variant_preset_stop7/control_40_seeds --json > $R/variant_preset_stop7/control_40_seeds/control_stdout.json
# the same learning experiment over the whole node graph (simulator + 4 robot processes, lockstep), 4 trials
mkdir -p $R/ros
nice -n 10 socbots forage learn --reinforcement A_dov --trials 4 --minutes 30 --seed 0 --ros --quiet --json --out $R/ros > $R/ros/learn_stdout.json
socbots forage report --out $R
