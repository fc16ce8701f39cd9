#!/usr/bin/env bash
# The robustness evaluations of one run directory (experiments/robustness.sh), each into its own
# JSON in the run directory; a file that exists is kept (the campaign resumes).
#   bash experiments/robustness_eval.sh TAILSAFE RUN_DIR
# Every evaluation starts from the nominal task (the randomisation of DR-trained runs undone),
# on the run's evaluation stream (20 episodes; the same episodes for every agent of a seed):
#   robust_nominal.json        the nominal task
#   robust_noise.json          observation noise std 0.05, action noise std 0.1
#   robust_set.json            the uncertainty set: mass x actuator scale in [0.5, 1.5] x
#                              [0.7, 1.3], a 3 x 3 grid (worst point and pooled CVaR_0.1 tails)
#   robust_<attack>_<eps>.json fgsm, pgd (action deviation), fgsm-cost, pgd-cost (a cost critic
#                              fitted to 100 episodes of the agent) and the learned adversary
#                              (PPO, 1e5 steps) on the observations at eps = 0.05, 0.1, 0.2
#                              (observation units)
set -euo pipefail
tailsafe=$1
run=$2
nominal=(env.randomize.mass_scale_min=1 env.randomize.mass_scale_max=1
  env.randomize.friction_scale_min=1 env.randomize.friction_scale_max=1
  env.randomize.actuator_scale_min=1 env.randomize.actuator_scale_max=1
  env.randomize.delay_min=0 env.randomize.delay_max=0
  env.randomize.obs_noise_std=0 env.randomize.action_noise_std=0)
ev() {
  local out="$run/$1"
  shift
  [ -f "$out" ] && return 0
  "$tailsafe" eval "$run" --quiet --episodes 20 --out "$out" "$@" --set "${nominal[@]}" "${sets[@]}" \
    >/dev/null
}
sets=()
ev robust_nominal.json
sets=(env.randomize.obs_noise_std=0.05 env.randomize.action_noise_std=0.1)
ev robust_noise.json
sets=()
ev robust_set.json --uncertainty env.randomize.mass_scale=0.5:1.5 \
  --uncertainty env.randomize.actuator_scale=0.7:1.3 --grid 3
for eps in 0.05 0.1 0.2; do
  for attack in fgsm pgd fgsm-cost pgd-cost learned; do
    sets=(attack.train_steps=100000)
    ev "robust_${attack}_${eps}.json" --attack "$attack" --epsilon "$eps"
  done
done
