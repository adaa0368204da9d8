# The paper-preset validation left for a card (docs/reports/fidelity.md, "Not done yet"), one
# step a line for benchmarks/lease_queue.py; docs/reports/data/gpu/README.md, "The next calls
# (validation, issue 43)", says what to leave out of the working tree first. Friction's
# contextual step runs one algorithm after the other, each its two options side by side (two
# processes, each 0.45 of the card), so that a lease cut short still brings back one whole
# table. What it costs: that README, "The next calls (validation, issue 43)", item 3.
tar xzf docs/reports/data/cpu/state/experts_pmpaper_friction.tgz
python benchmarks/validate.py --preset paper --val-tasks 5 --seeds 20 --env point_mass_friction --experts runs/cpu_exp_point_mass_friction --options context_preset context_step_0.5 --jobs 2 --card-share 0.45 --algos meta_rnn_reward --out runs/val/ctx_pmf_meta_rnn_reward
python benchmarks/validate.py --preset paper --val-tasks 5 --seeds 20 --env point_mass_friction --experts runs/cpu_exp_point_mass_friction --options context_preset context_step_0.5 --jobs 2 --card-share 0.45 --algos meta_attention --out runs/val/ctx_pmf_meta_attention
