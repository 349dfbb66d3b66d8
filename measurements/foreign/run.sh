#!/usr/bin/env bash
# GiB on a robosuite-made data set, end to end (issue #35). From the repository root:
#   bash measurements/foreign/run.sh [OUT]        (OUT: data_rs/ by default; about 20 min on 2 cores)
# 1. a separate venv for robosuite 1.5.1 (RS_VENV, .rs-venv/ by default): robosuite needs mujoco 3.x, this
#    project mujoco 4.x. pip resolves robosuite 1.5.1 to mujoco 4.2, which it cannot load models with
#    (an assertion in get_joint_qpos_addr), so mujoco 3.3.0 is put back; robomimic 0.3.0 (PyPI's newest)
#    goes in with --no-deps, for its SequenceDataset only (its trainer needs torchvision)
# 2. make_robosuite.py: the demos, robosuite's own tools (its README: ~10 min)
# 3. this project's 02, 03, 04 on the file, as a user would run them; 04 --export writes the curated copy
# 4. evaluate.py: detection against the separate labels; check_robomimic.py: robomimic reads the export
set -euo pipefail
OUT=${1:-data_rs}
RS=${RS_VENV:-.rs-venv}
P=.venv/bin/python
export MUJOCO_GL=${MUJOCO_GL:-egl} MPLBACKEND=Agg
# since issue #48 the venv is make robosuite-venv's (robosuite 1.5.2, requirements-robosuite.lock, robomimic 0.3.0
# --no-deps); run0/ was made in the earlier one (robosuite 1.5.1, mujoco 3.3.0, torch 2.13.0)
[ -x "$RS/bin/python" ] || make robosuite-venv RS_VENV="$RS"
mkdir -p "$OUT"
[ -f "$OUT/demos.hdf5" ] || "$RS/bin/python" measurements/foreign/make_robosuite.py --out "$OUT" 2>&1 \
  | grep -v "WARNING\|INFO\|DataCollectionWrapper\|Demonstration is" | tee "$OUT/make.log"
md5sum "$OUT/demos.hdf5" > "$OUT/md5_before.txt"
$P 02_bed.py --data "$OUT/demos.hdf5" --out "$OUT/bed.npz" --figures "$OUT/figures" > "$OUT/02.log"
$P 03_segment.py --data "$OUT/demos.hdf5" --out "$OUT/segments.npz" --subtasks pick place --figure '' | tee "$OUT/03.log"
$P 04_score.py --data "$OUT/demos.hdf5" --bed "$OUT/bed.npz" --segments "$OUT/segments.npz" --out "$OUT/mask_gib.npz" \
   --figures "$OUT/figures" --export "$OUT/curated.hdf5" | tee "$OUT/04_gib.log"
$P 04_score.py --data "$OUT/demos.hdf5" --bed "$OUT/bed.npz" --segments "$OUT/segments.npz" --out "$OUT/mask_lof.npz" \
   --method lof --figures '' > "$OUT/04_lof.log"
md5sum -c "$OUT/md5_before.txt"
$P measurements/foreign/evaluate.py "$OUT" | tee "$OUT/evaluate.log"
"$RS/bin/python" measurements/foreign/check_robomimic.py "$OUT/curated.hdf5" "$OUT/mask_gib.npz" 2>&1 \
   | grep -v "it/s\|loading\|using obs\|^$\|=====" | tee "$OUT/check_robomimic.log"
