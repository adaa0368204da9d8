# Meta-RNN-reward's PointMassFriction paper grid at 20 seeds on run34's experts, at the own
# reward step 0.5 that the validation tasks chose (docs/reports/fidelity.md, "Friction's
# contextual reward step"); its committed row ran at the shared 0.1. One step for
# benchmarks/lease_queue.py; docs/reports/data/gpu/README.md, "The next calls (validation,
# issue 43)", says what to leave out of the working tree. --out is not $OUT, which each call
# empties.
python benchmarks/gpu_grid.py --deadline 1500 --tag s20f --state-from s20b --envs point_mass_friction --keep-state --algos meta_rnn_reward --out /tmp/pack -- --seeds 20
