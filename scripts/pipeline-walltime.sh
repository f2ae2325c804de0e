#!/usr/bin/env bash
# Wall time of a `pipeline` job (label → train → evaluate → register) on a
# simulated log, through the real service: `uavcast sim`, then `uavcast
# serve` and `uavcast worker` on a fresh data dir, an admin key, the upload
# over REST, the job with the given parameters, `uavcast jobs watch` until it
# ends. Prints the job's end state, the worker's step lines and the total.
#
#   scripts/pipeline-walltime.sh [SECONDS] [PARAMS_JSON] [SEED]
#   (defaults: 60 s, '{}' = the default training config, seed 301)
#
# Needs a release build: cargo build --release -p uavcast
set -euo pipefail
SECONDS_SIM=${1:-60}
PARAMS=${2:-'{}'}
SEED=${3:-301}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BIN=${UAVCAST_BIN:-$ROOT/target/release/uavcast}
WORK=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
export ORT_DYLIB_PATH=${ORT_DYLIB_PATH:-$ROOT/third_party/ort/libonnxruntime.so.1.31.1}

"$BIN" sim --out "$WORK/sim" --seed "$SEED" --seconds "$SECONDS_SIM" >/dev/null
ADMIN=$("$BIN" keys create --role admin --data-dir "$WORK/data")
"$BIN" serve --bind 127.0.0.1:0 --data-dir "$WORK/data" --model-dir "$ROOT/models/default" 2>"$WORK/serve.log" &
for _ in $(seq 1 120); do
  ADDR=$(grep -o 'on http://[0-9.:]*' "$WORK/serve.log" | head -n1 | sed 's/on http:\/\///' || true)
  [ -n "$ADDR" ] && break
  sleep 0.5
done
[ -n "$ADDR" ] || { echo "server did not start:"; cat "$WORK/serve.log"; exit 1; }
"$BIN" worker --data-dir "$WORK/data" 2>"$WORK/worker.log" &

UPLOAD=$(curl -sf -H "Authorization: Bearer $ADMIN" \
  -F "rig=<$WORK/sim/rig.yaml" -F "camchain=<$WORK/sim/camchain.yaml" -F "log=@$WORK/sim/log.mcap" \
  "http://$ADDR/v1/uploads" | python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
START=$(date +%s)
JOB=$("$BIN" jobs submit --data-dir "$WORK/data" --kind pipeline --upload "$UPLOAD" --params "$PARAMS")
"$BIN" jobs watch --data-dir "$WORK/data" "$JOB" || true
END=$(date +%s)
"$BIN" jobs show --data-dir "$WORK/data" "$JOB" | python3 -c '
import json, sys
j = json.load(sys.stdin)
print("job", {k: v for k, v in j.items() if k in ("id", "state", "stage", "message", "error", "attempts")})
'
grep -i "step\|succeeded\|failed" "$WORK/worker.log" | tail -n 20 || true
echo "pipeline on a ${SECONDS_SIM}-s sim log (seed $SEED), params $PARAMS: $((END - START)) s wall"
echo "(work dir $WORK: serve.log, worker.log, data/)"
