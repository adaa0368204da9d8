# HalfCheetahVel's paper grid resumed from the committed state for a whole lease, one step for
# benchmarks/lease_queue.py; docs/reports/data/gpu/README.md, "The next calls (MuJoCo)", says
# what to leave out of the working tree and that `.whl` is carried. --deadline 1500 leaves the
# lease's last minutes to pack; --out is not $OUT, which each call empties.
python benchmarks/gpu_grid.py --deadline 1500 --tag paper --prefix mj --wheels .whl --envs half_cheetah_vel --algos airl meta_airl policy_meta_airl meta_rnn --preset paper --one-process --keep-state --deterministic --out /tmp/pack
