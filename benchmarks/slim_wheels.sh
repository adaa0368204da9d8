#!/usr/bin/env bash
# Shrinks the MJX wheels in .whl (from shared/tools/gpu-wheels.sh) so that they and the tracked
# tree fit a device call's 64 MiB: mujoco's viewer, studio and renderers and mujoco-mjx's test
# models are never imported by the envs. Run from the repo root after gpu-wheels.sh.
set -euo pipefail
cd .whl
zip -q -d mujoco-3*.whl 'mujoco/experimental/*' 'mujoco/_render_filament*' 'mujoco/_simulate*' \
  'mujoco/viewer*' 'mujoco/include/*' || true
zip -q -d mujoco_mjx-*.whl 'mujoco/mjx/test_data/*' || true
rm -f flask-*.whl flask_cors-*.whl websockets-*.whl blinker-*.whl itsdangerous-*.whl
du -sh .
