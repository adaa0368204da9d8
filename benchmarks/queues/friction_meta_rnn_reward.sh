# Meta-RNN-reward's PointMassFriction paper grid at 20 seeds on the committed s20b experts, at
# the own reward step 0.5 that its validation chose (evidence: docs/reports/fidelity.md,
# "Friction's contextual reward step"). One step for benchmarks/lease_queue.py; what to leave
# out of the working tree: docs/reports/data/gpu/README.md, "The next calls (validation, issue
# 43)". --out is not $OUT, which each call empties.
python benchmarks/gpu_grid.py --deadline 1500 --tag s20f --state-from s20b --envs point_mass_friction --keep-state --algos meta_rnn_reward --out /tmp/pack -- --seeds 20
