# The MuJoCo grids resumed from the committed state for a whole lease, for
# benchmarks/lease_queue.py (`start --lease S`: no step runs past the lease; a step that would
# start with under 4 min left runs nothing). docs/reports/data/gpu/README.md, "The next calls
# (MuJoCo)", says what to leave out of the working tree and that `.whl` is carried.
# --out is not $OUT, which each call empties; one folder a step, so that no step's archives
# overwrite another's (the same tag packs under the same names).
# 1. PEMIRL on HalfCheetahVel's paper experts and demos (issue 45, the open issue, before the
#    paper's last algorithm): a grid of its own, the experts from the paper tag's state.
python benchmarks/gpu_grid.py --deadline 1500 --tag pemirl --state-from paper --prefix mj --wheels .whl --envs half_cheetah_vel --algos pemirl --preset paper --one-process --keep-state --deterministic --out /tmp/pack/pemirl
# 2. HalfCheetahVel, the paper's four algorithms (three finished; Meta-RNN resumes).
python benchmarks/gpu_grid.py --deadline 1500 --tag paper --prefix mj --wheels .whl --envs half_cheetah_vel --algos airl meta_airl policy_meta_airl meta_rnn --preset paper --one-process --keep-state --deterministic --out /tmp/pack
# 3. Then AntVel's experts, before the two beyond the paper: Ant is the paper's Table 1 and half
#    of its Figure 3 (its grid comes after them; 20 seeds are to be measured first).
python benchmarks/gpu_grid.py --deadline 1500 --tag paper --prefix mj --wheels .whl --envs ant_vel --algos --preset paper --one-process --keep-state --deterministic --out /tmp/pack/ant
# 4. Then Meta-RNN-reward and Meta-Attention on HalfCheetahVel's experts: a grid of its own (the
#    four's folder, once finished, is skipped), the experts from the paper state.
python benchmarks/gpu_grid.py --deadline 1500 --tag beyond --state-from paper --prefix mj --wheels .whl --envs half_cheetah_vel --algos meta_rnn_reward meta_attention --preset paper --one-process --keep-state --deterministic --out /tmp/pack/beyond
