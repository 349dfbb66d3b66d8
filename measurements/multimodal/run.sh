#!/usr/bin/env bash
# Detection by grasp mode (issue #32): for each multimodal collection, 02 -> 03 -> 04 (gib, bed, lof, deminf)
# with every default, then evaluate.py. Usage (repository root):
#   bash measurements/multimodal/run.sh [ROOT]     ROOT: scratch folder (/work/mm by default), one subfolder
#   per collection, <config>_s<seed>/ (made here when missing: 01_collect.py --config <config> --seed <seed>)
set -euo pipefail
ROOT=${1:-/work/mm}
P=.venv/bin/python
export MUJOCO_GL=${MUJOCO_GL:-egl} MPLBACKEND=Agg
for cfg in multimodal multimodal-unbalanced; do for s in ${MM_SEEDS:-0 101}; do
  d=$ROOT/${cfg}_s$s; mkdir -p "$d"
  [ -f "$d/demos.hdf5" ] || $P 01_collect.py --config $cfg --seed $s --out "$d/demos.hdf5" --figures '' > "$d/01.log"
  [ -f "$d/bed_s2.npz" ] || $P 02_bed.py --data "$d/demos.hdf5" --out "$d/bed.npz" --figures '' > "$d/02.log"
  [ -f "$d/segments.npz" ] || $P 03_segment.py --data "$d/demos.hdf5" --out "$d/segments.npz" --figure '' > "$d/03.log"
  for m in gib bed lof deminf; do
    [ -f "$d/mask_$m.npz" ] || $P 04_score.py --data "$d/demos.hdf5" --bed "$d/bed.npz" --segments "$d/segments.npz" \
        --method $m --out "$d/mask_$m.npz" --figures '' > "$d/04_$m.log"
  done
  $P measurements/multimodal/evaluate.py "$d" > "$d/evaluate.log"
done; done
