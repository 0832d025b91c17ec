#!/bin/sh
# Issue 16's runs, on step budgets so they reproduce on any machine:
#   final      the committed model: 3500 steps with the smooth decoder, per-agent mode order and
#              lane topology, then 1500 steps more (--init, the cosine's tail) with the red
#              stop-line loss; then scripts/refresh-model.sh exports and checks it;
#   ablation   300-step runs of each change on every 4th training window (S=../sim/out/dataset);
#   real       the real-recording rows (SinD across cities, SinD and VTP-TL last 30 %);
#   evaluate   the real rows' evaluations and the ablation report;
#   real_long  SinD with 2400 cosine steps: Changchun's last 30 % and -> Chongqing (models/real/*_2400steps);
#   sind_select  the SinD recipe grid (augmentation, regularisation, window step), seeds 0-2, each trained
#              on Changchun's first 70 % and scored on its last 30 %: the only data a choice is made on
#              (Chongqing is the test set; Tianjin has no tracks here); prints the mean ratio per recipe;
#   sind_cross the recipe sind_select chose (SIND_PICK), trained on all of Changchun, scored on all of
#              Chongqing, seeds 0-2; and today's recipe (real_long) with seeds 1 and 2 for its spread.
# Usage (from model/): sh issue16_runs.sh final|ablation|real|evaluate|real_long|sind_select|sind_cross
#   [OUT=../build/issue16] [S=dataset]
# The default dataset: (cd ../sim && /usr/bin/python3 -m i2xsim.build_dataset --seed 1 --out out/dataset)
set -eu
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
PY=/usr/bin/python3
OUT=${OUT:-../build/issue16}
S=${S:-../sim/out/dataset}
STEPS=${STEPS:-300}
COMMON="--epochs 100 --batch-scenes 2 --lr 1.2e-3 --lr-schedule cosine --warmup-steps 50 --quiet --data-every 4"
NEW="--basis-degree 6 --sort-modes --lane-topology"
SIND=../../shared/data/real/sind
CC=sind:$SIND/Changchun/changchun_pudong_507_009:12+18
CQ=sind:$SIND/Chongqing/6_22_NR_1:12+18
V=vtp:../../shared/data/real/vtp-tl/DJI_0590_0.txt:8+12:0.1
# real_long's SinD recipe (2400 cosine steps from 1e-3) and the one sind_select chose on Changchun alone
SIND_LONG="--t-h 12 --t-f 18 --no-csi --epochs 800 --batch-scenes 4 --quiet --max-steps 2400 --lr 1e-3 \
  --lr-schedule cosine --warmup-steps 50 $NEW"
SIND_PICK=${SIND_PICK:-"--window-step 2 --hidden 32"}  # sind_select: the lowest mean of 3 seeds (0.703x)

train() {  # name, flags...
  name=$1; shift
  $PY -m i2xtraj train --out "$OUT/$name" "$@" > "$OUT/$name.log" 2>&1
}

case "${1:-}" in
ablation)
  mkdir -p "$OUT"
  train abl_before  --data $S $COMMON --max-steps $STEPS --t-omega 90 &
  train abl_full    --data $S $COMMON --max-steps $STEPS $NEW &
  wait
  train abl_points  --data $S $COMMON --max-steps $STEPS --sort-modes --lane-topology &
  train abl_nosort  --data $S $COMMON --max-steps $STEPS --basis-degree 6 --lane-topology &
  wait
  train abl_notopo  --data $S $COMMON --max-steps $STEPS --basis-degree 6 --sort-modes &
  train abl_omega90 --data $S $COMMON --max-steps $STEPS $NEW --t-omega 90 &
  wait
  train abl_red     --data $S $COMMON --max-steps $STEPS $NEW --red-line-weight 0.2
  ;;
real)
  mkdir -p "$OUT"
  R="--epochs 200 --batch-scenes 4 --quiet --max-steps ${REAL_STEPS:-600}"
  # SinD pedestrians: heads have no position, so no CSI; train all of Changchun for the cross-city row.
  train sind_cc_all $R --data $CC --t-h 12 --t-f 18 --no-csi --train-fraction 1.0 $NEW &
  train sind_cc_70  $R --data $CC --t-h 12 --t-f 18 --no-csi $NEW &
  wait
  train sind_cc_all_before $R --data $CC --t-h 12 --t-f 18 --no-csi --train-fraction 1.0 &
  train vtp_70 $R --data $V --t-h 8 --t-f 12 --no-map $NEW &
  wait ;;
real_long)  # SinD with a longer cosine budget, chosen on Changchun's own last 30 % (6000 overfit)
  mkdir -p "$OUT"
  train sind_cc_70_2400 --data $CC --t-h 12 --t-f 18 --no-csi --epochs 800 \
    --batch-scenes 4 --quiet --max-steps 2400 --lr 1e-3 --lr-schedule cosine --warmup-steps 50 $NEW
  $PY -m i2xtraj evaluate --checkpoint "$OUT/sind_cc_70_2400/checkpoint.pt" --data $CC \
    --out "$OUT/eval_sind_cc_test_2400" --no-robustness --quiet
  train sind_cc_all_2400 --data $CC --t-h 12 --t-f 18 --no-csi --train-fraction 1.0 --epochs 800 \
    --batch-scenes 4 --quiet --max-steps 2400 --lr 1e-3 --lr-schedule cosine --warmup-steps 50 $NEW
  $PY -m i2xtraj evaluate --checkpoint "$OUT/sind_cc_all_2400/checkpoint.pt" --data $CQ --split all \
    --out "$OUT/eval_sind_cc_to_cq_2400" --no-robustness --quiet ;;
sind_select)  # every run 2400 cosine steps as real_long; a recipe = extra train flags
  mkdir -p "$OUT"
  for seed in 0 1 2; do
    for recipe in "base=" "rotmir=--augment rotate,mirror" "rms=--augment rotate,mirror,scale" "h32=--hidden 32" \
        "ws2=--window-step 2" "off0=--offmap-weight 0" "ws2h32=--window-step 2 --hidden 32" \
        "ws2rms=--window-step 2 --augment rotate,mirror,scale" \
        "ws2h16=--window-step 2 --hidden 16" "ws1h32=--window-step 1 --hidden 32"; do
      # (the last two were tried after the chosen recipe's Chongqing rows; not scored there)
      name=sel_${recipe%%=*}_s$seed
      # shellcheck disable=SC2086
      train $name --data $CC $SIND_LONG --seed $seed ${recipe#*=}
      $PY -m i2xtraj evaluate --checkpoint "$OUT/$name/checkpoint.pt" --data $CC --out "$OUT/eval_$name" \
        --no-robustness --quiet > /dev/null
    done
  done
  # seed 0 only: weight decay 0.05, mirror alone, early stopping on the last 20 % of the 70 %
  for recipe in "wd05=--weight-decay 0.05" "mir=--augment mirror" "val20=--val-fraction 0.2"; do
    name=sel_${recipe%%=*}_s0
    # shellcheck disable=SC2086
    train $name --data $CC $SIND_LONG --seed 0 ${recipe#*=}
    $PY -m i2xtraj evaluate --checkpoint "$OUT/$name/checkpoint.pt" --data $CC --out "$OUT/eval_$name" \
      --no-robustness --quiet > /dev/null
  done
  $PY -m i2xtraj evaluate --checkpoint "$OUT/sel_val20_s0/checkpoint_best.pt" --data $CC \
    --out "$OUT/eval_sel_val20best_s0" --no-robustness --quiet > /dev/null
  $PY - "$OUT" <<'PYEOF'
import collections, glob, json, os, re, sys
g = collections.defaultdict(list)
for p in sorted(glob.glob(os.path.join(sys.argv[1], "eval_sel_*", "report.json"))):
    name = re.sub(r"_s\d$", "", os.path.basename(os.path.dirname(p))[len("eval_sel_"):])
    g[name].append(json.load(open(p))["ratios"]["CV-recorded"]["ratio"])
for k, v in sorted(g.items(), key=lambda kv: sum(kv[1]) / len(kv[1])):
    print(f"{k:10s} seeds {len(v)} mean {sum(v) / len(v):.3f}  " + " ".join(f"{x:.3f}" for x in v))
PYEOF
  ;;
sind_cross)
  mkdir -p "$OUT"
  for seed in 0 1 2; do
    # shellcheck disable=SC2086
    train sind_cc_all_pick_s$seed --data $CC --train-fraction 1.0 $SIND_LONG --seed $seed $SIND_PICK
    $PY -m i2xtraj evaluate --checkpoint "$OUT/sind_cc_all_pick_s$seed/checkpoint.pt" --data $CQ --split all \
      --out "$OUT/eval_sind_cc_to_cq_pick_s$seed" --no-robustness --quiet
  done
  for seed in 1 2; do
    train sind_cc_all_2400_s$seed --data $CC --train-fraction 1.0 $SIND_LONG --seed $seed
    $PY -m i2xtraj evaluate --checkpoint "$OUT/sind_cc_all_2400_s$seed/checkpoint.pt" --data $CQ --split all \
      --out "$OUT/eval_sind_cc_to_cq_2400_s$seed" --no-robustness --quiet
  done ;;
final)
  mkdir -p "$OUT"
  F="--data $S --epochs 100 --batch-scenes 2 --lr 1.2e-3 --lr-schedule cosine --quiet"
  train smooth $F --warmup-steps 50 --max-steps 3500 $NEW
  train final $F --warmup-steps 0 --max-steps 5000 --init "$OUT/smooth/checkpoint.pt" --red-line-weight 0.2
  echo "then: ../scripts/refresh-model.sh $OUT/final/checkpoint.pt $S" ;;
evaluate)
  E="--no-robustness --quiet"
  $PY -m i2xtraj evaluate --checkpoint "$OUT/sind_cc_all/checkpoint.pt" --data $CQ --split all \
    --out "$OUT/eval_sind_cc_to_cq" $E
  $PY -m i2xtraj evaluate --checkpoint "$OUT/sind_cc_all_before/checkpoint.pt" --data $CQ --split all \
    --out "$OUT/eval_sind_cc_to_cq_before" $E
  $PY -m i2xtraj evaluate --checkpoint "$OUT/sind_cc_70/checkpoint.pt" --data $CC --out "$OUT/eval_sind_cc_test" $E
  $PY -m i2xtraj evaluate --checkpoint "$OUT/vtp_70/checkpoint.pt" --data $V --out "$OUT/eval_vtp_test" $E
  $PY -m i2xtraj.demo_physics --checkpoint "$OUT/final/checkpoint.pt" --observed > "$OUT/demo_physics_final.json"
  $PY -m i2xtraj evaluate --checkpoint "$OUT/abl_full/checkpoint.pt" --data $S --every 20 --out "$OUT/eval_ablation" $E \
    --ablation "before issue 16 (points, interval slots, nearest lanes, T_Omega 90)=$OUT/abl_before/checkpoint.pt" \
    --ablation "w/o smooth decoder=$OUT/abl_points/checkpoint.pt" \
    --ablation "w/o per-agent mode order=$OUT/abl_nosort/checkpoint.pt" \
    --ablation "w/o lane topology=$OUT/abl_notopo/checkpoint.pt" \
    --ablation "T_Omega 90 s=$OUT/abl_omega90/checkpoint.pt" \
    --ablation "with the red stop-line loss (weight 0.2)=$OUT/abl_red/checkpoint.pt" \
    --ablation-note "All $STEPS steps, batch 2, cosine from 1.2e-3, every 4th training window of $S, seed 0." \
    --real "SinD Changchun -> all of Chongqing, 12 -> 18=$OUT/eval_sind_cc_to_cq/report.json" \
    --real "SinD Changchun -> all of Chongqing, 12 -> 18, before issue 16=$OUT/eval_sind_cc_to_cq_before/report.json" \
    --real "SinD Changchun last 30 %, 12 -> 18=$OUT/eval_sind_cc_test/report.json" \
    --real "VTP-TL DJI_0590_0 last 30 %, 8 -> 12 (0.1 m/px assumed)=$OUT/eval_vtp_test/report.json" ;;
*)
  echo "usage: sh issue16_runs.sh final|ablation|real|evaluate|real_long|sind_select|sind_cross" >&2; exit 2 ;;
esac
