#!/usr/bin/env bash
# Detection by grasp mode (issue #32): for each multimodal collection, 02 -> 03 -> 04 (gib, bed, lof, deminf)
# with every default, then evaluate.py; the crowd collection of the same seed (02 -> 04 gib) for versus_crowd.py;
# the tables into ROOT. Usage (repository root; `make multimodal`):
#   bash measurements/multimodal/run.sh [ROOT]     ROOT: scratch folder (mm/ by default, git-ignored), one
#   subfolder per collection, <config>_s<seed>/ (made here when missing: 01_collect.py --config <config> --seed <seed>)
# About 25 min on 2 cores (each collection: 01 ~30 s, 02 ~1.5 min, 04's four masks ~2 min).
set -euo pipefail
ROOT=${1:-mm}
HERE=measurements/multimodal
P=.venv/bin/python
export MUJOCO_GL=${MUJOCO_GL:-egl} MPLBACKEND=Agg
SEEDS=${MM_SEEDS:-0 101}
for s in $SEEDS; do      # the crowd twin: the same users, plans and episodes, one way to pick
  d=$ROOT/crowd_s$s; mkdir -p "$d"
  [ -f "$d/demos.hdf5" ] || $P 01_collect.py --config crowd --seed $s --out "$d/demos.hdf5" --figures '' > "$d/01.log"
  [ -f "$d/bed_s2.npz" ] || $P 02_bed.py --data "$d/demos.hdf5" --out "$d/bed.npz" --figures '' > "$d/02.log"
  [ -f "$d/segments.npz" ] || $P 03_segment.py --data "$d/demos.hdf5" --out "$d/segments.npz" --figure '' > "$d/03.log"
  [ -f "$d/mask_gib.npz" ] || $P 04_score.py --data "$d/demos.hdf5" --bed "$d/bed.npz" --segments "$d/segments.npz" \
      --out "$d/mask_gib.npz" --figures '' > "$d/04_gib.log"
done
for cfg in multimodal multimodal-unbalanced; do for s in $SEEDS; do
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
# the tables, into ROOT (never over the committed copies in measurements/multimodal/: compare them by hand)
$P $HERE/summarize.py "$ROOT" > "$ROOT/detection.md"
for cfg in multimodal multimodal-unbalanced; do for s in $SEEDS; do
  $P $HERE/versus_crowd.py "$ROOT/crowd_s$s" "$ROOT/${cfg}_s$s"
done; done > "$ROOT/versus_crowd.txt"
echo "wrote $ROOT/detection.md, $ROOT/versus_crowd.txt and $ROOT/<collection>/{by_mode.json,latents_by_mode.png}"
