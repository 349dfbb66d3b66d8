#!/usr/bin/env bash
# GiB on a LeRobotDataset v3.0, end to end (issue #51). From the repository root:
#   bash measurements/lerobot/run.sh [OUT]        (OUT: lr/ by default; about 15 min on 2 cores, the venv aside)
# 1. a separate venv for lerobot 0.4.4 (LR_VENV, .lr-venv/ by default): lerobot needs torch < 2.11, this project
#    torch 2.13; pip takes torch 2.10 with its CUDA libraries (about 3 GB, 3 min here)
# 2. the crowd (collection 0) with both cameras (01 --obs image), converted by LeRobot's own writer (convert.py)
# 3. same_mask.sh: 02-04 on the HDF5 and on the LeRobot folder, as a user runs them; the two masks compared
# 4. 04 --export DIR: the curated LeRobot folder; check_export.py: LeRobot loads it, every frame and camera, and
#    its frames are the source's; a LeRobot Diffusion Policy trains 200 steps on it (lerobot-train, CPU)
set -euo pipefail
OUT=${1:-lr}
LR=${LR_VENV:-.lr-venv}
P=.venv/bin/python
export MUJOCO_GL=${MUJOCO_GL:-egl} MPLBACKEND=Agg HF_HUB_OFFLINE=1
if [ ! -x "$LR/bin/python" ]; then
  python3 -m venv "$LR"
  "$LR/bin/pip" install -q lerobot==0.4.4 torch==2.10.0 h5py==3.16.0
fi
mkdir -p "$OUT"
[ -f "$OUT/demos.hdf5" ] || $P 01_collect.py --obs image --out "$OUT/demos.hdf5" --figures '' > "$OUT/01.log"
[ -d "$OUT/crowd_lerobot" ] || "$LR/bin/python" measurements/lerobot/convert.py --data "$OUT/demos.hdf5" \
  --out "$OUT/crowd_lerobot" 2>&1 | grep "^wrote" | tee "$OUT/convert.log"
bash measurements/lerobot/same_mask.sh "$OUT" | tee "$OUT/same_mask.log"
rm -rf "$OUT/curated"   # this script's own export of an earlier run (an export never replaces a folder)
s=$(date +%s.%N)
$P 04_score.py --data "$OUT/crowd_lerobot" --bed "$OUT/from_lerobot/bed.npz" --segments "$OUT/from_lerobot/segments.npz" \
  --out "$OUT/mask_export.npz" --figures '' --export "$OUT/curated" | tail -1 | tee "$OUT/export.log"
echo "04 with --export: $(echo "$(date +%s.%N) - $s" | bc) s" | tee -a "$OUT/export.log"
"$LR/bin/python" measurements/lerobot/check_export.py --source "$OUT/crowd_lerobot" --export "$OUT/curated" \
  --mask "$OUT/mask_export.npz" 2>&1 | grep -v "^\[" | tee "$OUT/check_export.log"
rm -rf "$OUT/train_diffusion"
"$LR/bin/lerobot-train" --dataset.repo_id=gib/curated --dataset.root="$OUT/curated" --dataset.video_backend=pyav \
  --policy.type=diffusion --policy.down_dims="[64,128,256]" --policy.device=cpu --policy.push_to_hub=false --steps=200 --batch_size=8 \
  --num_workers=0 --log_freq=20 --save_checkpoint=false --wandb.enable=false --output_dir="$OUT/train_diffusion" \
  2>&1 | grep -E "step:|loss|Error|error" | tee "$OUT/train_diffusion.log"
