# PEMIRL, Meta-RNN-reward and Meta-Attention on HalfCheetahVel's paper experts (issue 45), for a
# whole lease, one step for benchmarks/lease_queue.py, once the four of
# mujoco_half_cheetah_vel.sh have finished (their run folder is finished, so a grid of its own:
# --tag beyond, the experts unpacked from the paper tag's state, the same demos by their sha256).
# docs/reports/data/gpu/README.md, "The next calls (MuJoCo)", says what to leave out of the
# working tree and that `.whl` is carried. --deadline 1500 leaves the lease's last minutes to
# pack; --out is not $OUT, which each call empties.
python benchmarks/gpu_grid.py --deadline 1500 --tag beyond --state-from paper --prefix mj --wheels .whl --envs half_cheetah_vel --algos pemirl meta_rnn_reward meta_attention --preset paper --one-process --keep-state --deterministic --out /tmp/pack
