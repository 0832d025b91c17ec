#!/usr/bin/env bash
# Refresh the committed model (models/i2xtraj-rt/) from a training checkpoint,
# and everything derived from it, in one command (models/README.md "Refresh"):
#
#   scripts/refresh-model.sh CHECKPOINT DATASET [-- EXTRA EVALUATE ARGS]
#
#   1. export: ONNX, card, torch weights, golden scenes, calibration set
#      (DATASET's test split gives the golden scenes);
#   2. evaluate --every 20 on DATASET's held-out test split (report.md/.json,
#      the committed real-recording rows of models/real/ beside it; extra
#      arguments after -- go to evaluate, e.g. --no-robustness or --ablation),
#      then export --metrics-only so the card takes the evaluation's summary;
#   3. the fixed-point calibration (quant_params.json, quant_report.*);
#   4. configure + build the fixed-point golden test and the layer report
#      (preset $I2X_PRESET, default host-release), write the fixed output hash
#      tests/golden/i2xtraj_rt_fixed_golden.txt from the test's own output and
#      the layer report tests/golden/i2xtraj_rt_fixed_layers.md, then run both
#      checks (the golden test must pass with the new hash: bounds of float,
#      no allocation, no saturation on clean scenes);
#   5. print what changed (before -> after) and the files git sees modified.
#
# Idempotent: every step overwrites its outputs (export replaces golden/), so a
# second run with the same checkpoint gives the same files. The generated C++
# evaluation (models/i2xtraj-rt/cpp_eval/) is not re-run (see models/README.md);
# it is reported as stale. Exits non-zero at the first step that fails.
set -euo pipefail
usage() {
  echo "usage: $0 CHECKPOINT DATASET [-- EXTRA EVALUATE ARGS]" >&2
  exit 2
}
[ $# -ge 2 ] || usage
ckpt=$(realpath "$1")
data=$(realpath "$2")
shift 2
if [ $# -gt 0 ]; then
  [ "$1" = "--" ] || usage
  shift
fi
extra_eval=("$@")
[ -f "$ckpt" ] || { echo "$0: no checkpoint $ckpt" >&2; exit 2; }
[ -f "$data/splits.json" ] || { echo "$0: $data is not a dataset folder (no splits.json)" >&2; exit 2; }

cd "$(dirname "$0")/.."
root=$(pwd)
preset=${I2X_PRESET:-host-release}
py=/usr/bin/python3
run() { nice -n "${I2X_NICE:-10}" "$@"; }
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
model=models/i2xtraj-rt
hash_file=tests/golden/i2xtraj_rt_fixed_golden.txt
layers=tests/golden/i2xtraj_rt_fixed_layers.md
log=build/refresh-model
mkdir -p "$log"
rm -rf "$log/before"
mkdir -p "$log/before"
for f in "$model/model_card.json" "$model/quant_params.json" "$hash_file"; do
  [ -f "$f" ] && cp "$f" "$log/before/"
done
t0=$(date +%s)
step() { echo "== $(($(date +%s) - t0)) s: $*"; }

step "export $ckpt"
(cd model && run $py -m i2xtraj export --checkpoint "$ckpt" --data "$data" --out "../$model") \
  >"$log/export.log" 2>&1 || { tail -20 "$log/export.log"; exit 1; }

step "evaluate (every 20th window of the test split) -> $model/report.md"
real=()
for r in "SinD pedestrians, trained on Changchun, scored on all of Chongqing, 12 -> 18=sind_changchun_to_chongqing_12+18" \
  "the same, 2400 cosine steps=sind_changchun_to_chongqing_12+18_2400steps" \
  "the same, windows every 2 steps, hidden 32 (chosen on Changchun alone)=sind_changchun_to_chongqing_12+18_window2_hidden32" \
  "the same before issue 16 (points, interval slots, nearest lanes)=sind_changchun_to_chongqing_12+18_before16" \
  "SinD Changchun pedestrians, last 30 %, 12 -> 18=sind_changchun_12+18" \
  "SinD Changchun last 30 %, 2400 cosine steps=sind_changchun_12+18_2400steps" \
  "SinD Changchun last 30 %, windows every 2 steps, hidden 32=sind_changchun_12+18_window2_hidden32" \
  "VTP-TL DJI_0590_0 vehicles, last 30 %, 8 -> 12 (every 9th frame; 0.1 m/px assumed)=vtp_tl_8+12"; do
  f="models/real/${r#*=}/report.json"
  [ -f "$f" ] && real+=(--real "${r%%=*}=../$f")
done
(cd model && run $py -m i2xtraj evaluate --checkpoint "$ckpt" --data "$data" --out "../$model" \
  --split test --every 20 --quiet "${real[@]}" "${extra_eval[@]}") >"$log/evaluate.log" 2>&1 ||
  { tail -20 "$log/evaluate.log"; exit 1; }
(cd model && run $py -m i2xtraj export --checkpoint "$ckpt" --data "$data" --out "../$model" \
  --metrics-only) >>"$log/export.log" 2>&1 || { tail -20 "$log/export.log"; exit 1; }

step "fixed-point calibration -> $model/quant_params.json"
run $py -m quant.calibrate --model-dir "$model" >"$log/calibrate.log" 2>&1 ||
  { tail -20 "$log/calibrate.log"; exit 1; }

step "build ($preset): the fixed-point golden test and the layer report"
run cmake --preset "$preset" >"$log/build.log" 2>&1
run cmake --build --preset "$preset" -j2 --target i2xtraj_rt_fixed_golden_test \
  i2xtraj_rt_fixed_layer_report >>"$log/build.log" 2>&1 || { tail -30 "$log/build.log"; exit 1; }
bin=build/$preset/tests/golden

step "fixed output hash -> $hash_file"
filter=--gtest_filter=I2xTrajRtFixedGolden.SameBytesEverywhereWithinBoundsOfFloatNoAllocation
"$bin/i2xtraj_rt_fixed_golden_test" "$filter" >"$log/fixed_golden.log" 2>&1 || true
measured=$(grep -o 'fixed vs float on .*' "$log/fixed_golden.log" || true)
hash=$(grep -o 'output hash [0-9a-f]\{16\}' "$log/fixed_golden.log" | awk '{print $3}' || true)
[ -n "$hash" ] || { cat "$log/fixed_golden.log"; echo "$0: the test printed no hash" >&2; exit 1; }
echo "$hash" >"$hash_file"

step "layer report -> $layers"
"$bin/i2xtraj_rt_fixed_layer_report" --out "$layers" >"$log/layers.log" 2>&1 ||
  { tail -20 "$log/layers.log"; exit 1; }

step "checks: the fixed golden test with the new hash, the layer report's bounds"
status=0
"$bin/i2xtraj_rt_fixed_golden_test" >"$log/fixed_golden.log" 2>&1 ||
  { status=1; grep -B2 -A6 "Failure" "$log/fixed_golden.log" | head -40; }
"$bin/i2xtraj_rt_fixed_layer_report" --check --out "$log/layers_check.md" >>"$log/layers.log" 2>&1 ||
  { status=1; tail -20 "$log/layers.log"; }

step "done; what changed"
$py - "$log/before" "$model" "$hash_file" "$measured" <<'EOF'
import json, sys
from pathlib import Path
before, model, hash_file, measured = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]), sys.argv[4]
def load(p):
    return json.loads(p.read_text()) if p.is_file() else {}
old, new = load(before / "model_card.json"), load(model / "model_card.json")
def row(label, a, b):
    print(f"  {label:<28} {a!s:>20} -> {b!s}")
row("ONNX sha256", old.get("onnx_sha256", "-")[:16], new.get("onnx_sha256", "-")[:16])
row("parameters", old.get("parameters", "-"), new.get("parameters", "-"))
row("sizes (changed keys)", "", {k: v for k, v in new.get("sizes", {}).items() if old.get("sizes", {}).get(k) != v})
for k in ("test_samples", "minADE", "minFDE", "MR", "minJointADE", "minJointFDE", "minJointMR",
          "joint_minFDE_vs_CV", "MR_vs_CV"):
    a, b = old.get("metrics", {}).get(k, "-"), new.get("metrics", {}).get(k, "-")
    f = lambda v: f"{v:.4f}" if isinstance(v, float) else v
    row(f"metrics.{k}", f(a), f(b))
qa, qb = load(before / "quant_params.json"), load(model / "quant_params.json")
acts = lambda q: q.get("calibration", {}).get("activations", "-")
row("fixed point int8/int16", acts(qa), acts(qb))
ha = (before / hash_file.name).read_text().strip() if (before / hash_file.name).is_file() else "-"
row("fixed output hash", ha, hash_file.read_text().strip())
print(f"  golden test: {measured}")
EOF
git status --short -- "$model" tests/golden | grep -v "$model/golden/" | sed 's/^/  /'
echo "  and $(git status --short -- "$model/golden" | wc -l) files under $model/golden/;" \
  "$model/cpp_eval/ is stale: re-run evaluate --cpp as models/README.md says"
echo "logs: $log/; $(($(date +%s) - t0)) s in all"
exit $status
