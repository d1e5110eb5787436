#!/usr/bin/env bash
# Are the outputs of two dvl_gapfill binaries the same? For refactors that must not change
# behaviour (issue #25). Runs, with each binary: eval --json on the MissBeamNet test split,
# eval --self-score on it, BeamsNet missions 8-9 eval --self-score --outages 10,
# scripts/a50_score.py with and without the A50 bank, scripts/a50_loro.py, and a retrain of the
# A50 m12 model; then compares: byte-identical files (a50_loro.py's wall-time line aside) and
# the same m12 model (scripts/same_model.py). Needs ../shared/data; about 10 minutes per binary.
# Usage: scripts/outputs_unchanged.sh OLD_BINARY NEW_BINARY [WORK_DIR]   (exit 1 on a difference)
set -uo pipefail
cd "$(dirname "$0")/.."
old=$1 new=$2 work=${3:-$(mktemp -d)}
data=../shared/data
export RAYON_NUM_THREADS=1
run() {
  local bin=$1 out=$2
  mkdir -p "$out"
  "$bin" eval --json "$out/eval_test.json" > "$out/eval_test.log" 2>&1
  "$bin" eval --self-score --json "$out/eval_self.json" > "$out/eval_self.log" 2>&1
  "$bin" eval --data $data/beamsnet/beamsnet_trainval.csv --missions 8,9 --outages 10 --self-score \
    --json "$out/m89.json" > "$out/m89.log" 2>&1
  python3 scripts/a50_score.py "$bin" $data/waterlinked_a50 models/water_linked_a50 > "$out/a50_bank.txt" 2>&1
  python3 scripts/a50_score.py "$bin" $data/waterlinked_a50 > "$out/a50_nobank.txt" 2>&1
  python3 scripts/a50_loro.py --bin "$bin" --out "$out/loro" 2>&1 | grep -v "seconds per fold" > "$out/a50_loro.txt"
  "$bin" train --bag $data/waterlinked_a50/wl_dvl_circle --bag $data/waterlinked_a50/wl_dvl_fast_rectangle \
    --bag $data/waterlinked_a50/wl_dvl_slow_rectangle --config config/presets/water_linked_a50.yaml \
    --patterns m12 --out "$out/m12" > "$out/train.log" 2>&1
}
run "$old" "$work/old"
run "$new" "$work/new"
status=0
for f in eval_test.json eval_self.json m89.json a50_bank.txt a50_nobank.txt a50_loro.txt; do
  if cmp -s "$work/old/$f" "$work/new/$f"; then echo "same: $f"; else echo "DIFFERENT: $f"; status=1; fi
done
python3 scripts/same_model.py "$work/old/m12/lstm_m12.safetensors" "$work/new/m12/lstm_m12.safetensors" | tail -1 || status=1
echo "outputs in $work"
exit $status
