#!/usr/bin/env bash
# The networks on a GPU: one prepared script for a GPU machine (a Python torch
# with CUDA, no network, none of Debian's -dev packages). It
#   1. builds the networks-only mode (MAGIST3R_NETWORKS_ONLY) against that
#      torch's LibTorch, with the header-only libraries of device_deps/headers;
#   2. checks parity on the GPU: the reference implementations (device_deps/refs,
#      imported, never modified) write vectors with random weights on the
#      device, `magist3r parity` runs our port on the same device and compares
#      every output: float32 within 1e-4, bf16 autocast within 5e-2 (relative
#      to each output's largest value; docs/device_check.md says why);
#   3. times VGGT-1B (10 frames, 518x392), VGGT-Omega-1B (10 frames at the
#      416 px pipeline size, 480x368), SALAD per image and MAGMA per merge,
#      ours and the reference's in the same run, with peak GPU memory;
#   4. measures the learned front end's input frames per second for 2 and 8
#      agents (windows of 10 every 5th frame, random weights);
# and writes one results file, OUT/device_check.json (format:
# docs/device_check.md), with the logs of every step beside it.
#
#   bash scripts/pack_device_deps.sh            # here, once: fills device_deps/
#   bash scripts/device_check.sh [--cpu] [--out DIR] [--python PY] [--skip-build | --bin MAGIST3R]
#
# --bin uses a magist3r binary that is already built (the full build has every
# network command) instead of building the networks-only mode.
# --cpu checks the script itself on a CPU machine: Debian's LibTorch, small
# sizes, the same steps (nothing it prints is a GPU figure). OUT defaults to
# $OUT (the device tool's output folder) or out/device_check. On a GPU the whole
# script is sized to finish in 8 minutes; every step has its own time limit, and
# a failed step is recorded and the next one runs.
set -uo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
MODE=cuda
DEST=${OUT:-$ROOT/out/device_check}
PY=${PYTHON:-python3}
BUILD=1
BIN_OVERRIDE=""
while (($#)); do
  case "$1" in
    --cpu) MODE=cpu; shift ;;
    --out) DEST=$2; shift 2 ;;
    --python) PY=$2; shift 2 ;;
    --skip-build) BUILD=0; shift ;;
    --bin) BIN_OVERRIDE=$2; BUILD=0; shift 2 ;;
    *) echo "device_check.sh: unknown argument '$1' (see the header of $0)" >&2; exit 2 ;;
  esac
done
DEPS=$ROOT/device_deps
REFS=$DEPS/refs
PARTS=$DEST/parts
SCRATCH=$(mktemp -d "${TMPDIR:-/tmp}/device_check.XXXXXX")
trap 'rm -rf "$SCRATCH"' EXIT
mkdir -p "$PARTS" "$DEST/logs"
: >"$PARTS/steps.jsonl"
T0=$(date +%s)
# The step limits are sized for the GPU machine's 16 cores; a --cpu check on a
# small shared box gets four times as long.
LIMIT_SCALE=1
[ "$MODE" = cpu ] && LIMIT_SCALE=4

# step NAME LIMIT_S COMMAND...: runs the command with a time limit, its output
# in logs/NAME.log, one line in steps.jsonl.
step() {
  local name=$1 limit=$(($2 * LIMIT_SCALE)) rc=0 s ms
  shift 2
  s=$(date +%s%N)
  timeout "$limit" "$@" >"$DEST/logs/$name.log" 2>&1 || rc=$?
  ms=$((($(date +%s%N) - s) / 1000000))
  printf '{"step": "%s", "rc": %d, "seconds": %d.%03d, "log": "logs/%s.log"}\n' "$name" "$rc" $((ms / 1000)) \
    $((ms % 1000)) "$name" >>"$PARTS/steps.jsonl"
  printf 'device_check: %-30s rc %-3d %4d.%01d s (total %d s)\n' "$name" "$rc" $((ms / 1000)) $((ms % 1000 / 100)) \
    $(($(date +%s) - T0)) >&2
  return $rc
}

for r in vggt vggt_omega salad dinov2 magist3r; do
  [ -d "$REFS/$r" ] || { echo "device_check.sh: $REFS/$r is missing (run scripts/pack_device_deps.sh here first)" >&2; exit 1; }
done
"$PY" -c 'import torch' 2>/dev/null || { echo "device_check.sh: $PY has no torch (--python PY)" >&2; exit 1; }
if [ "$MODE" = cuda ]; then
  "$PY" -c 'import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)' ||
    { echo "device_check.sh: torch sees no CUDA device (--cpu checks the script on a CPU)" >&2; exit 1; }
  DEV=cuda
  THREADS=0  # ours: LibTorch's default
else
  DEV=cpu
  THREADS=$(nproc)
fi
# The reference scripts build their models on the CPU before moving them.
REF_THREADS=$(nproc)
"$PY" - "$PARTS/machine.json" "$MODE" <<'PY'
import json, os, platform, subprocess, sys
import torch
m = {"mode": sys.argv[2], "host": platform.node(), "cpu_cores": os.cpu_count(), "python": platform.python_version(),
     "torch": torch.__version__, "cuda": torch.version.cuda, "gpu": None, "gpu_memory_mib": None}
if torch.cuda.is_available():
    p = torch.cuda.get_device_properties(0)
    m["gpu"], m["gpu_memory_mib"] = p.name, p.total_memory // 2**20
    try:
        m["driver"] = subprocess.run(["nvidia-smi", "--query-gpu=driver_version", "--format=csv,noheader"],
                                     capture_output=True, text=True, timeout=20).stdout.strip()
    except Exception:
        m["driver"] = None
json.dump(m, open(sys.argv[1], "w"), indent=2)
print(m)
PY

# 1. The networks-only build.
B=$ROOT/build-device-$MODE
BIN=${BIN_OVERRIDE:-$B/magist3r}
if [ "$BUILD" = 1 ]; then
  cmake_args=(-S "$ROOT" -B "$B" -DCMAKE_BUILD_TYPE=Release -DMAGIST3R_NETWORKS_ONLY=ON
              -DMAGIST3R_HEADER_DEPS="$DEPS/headers")
  command -v ninja >/dev/null && cmake_args+=(-G Ninja)
  if [ "$MODE" = cuda ]; then
    cmake_args+=(-DCMAKE_PREFIX_PATH="$("$PY" -c 'import torch.utils; print(torch.utils.cmake_prefix_path)')")
  fi
  # 16 cores build it in a few minutes; a 2-core box (--cpu) takes far longer.
  limit=420
  [ "$MODE" = cpu ] && limit=900
  step build $limit bash -c "cmake $(printf '%q ' "${cmake_args[@]}") && cmake --build $(printf '%q' "$B") -j $(nproc) --target magist3r"
fi
if [ ! -x "$BIN" ]; then
  echo "device_check.sh: no $BIN (the build failed: $DEST/logs/build.log)" >&2
  "$PY" scripts/device_check_report.py "$PARTS" "$DEST/device_check.json" --mode "$MODE"
  exit 1
fi

# 2. Parity on the device: dev widths (the shipped vectors' configurations), in
# float32 and under bf16 autocast; the reference writes the vectors there.
V=$SCRATCH/vectors
parity() {  # network script-and-args... ; writes vectors to $V/<network>_<autocast>
  local net=$1 autocast=$2 tol=$3 vecdir cfg
  shift 3
  vecdir=$V/${net}_$autocast
  mkdir -p "$vecdir"
  step "vectors_${net}_$autocast" 300 "$PY" "$@" --device "$DEV" --autocast "$autocast" --out "$vecdir" || return 0
  case "$net" in
    vggt) cfg=$vecdir/dev.json; vec=$vecdir/dev.safetensors ;;
    vggt-omega) cfg=$vecdir/parity/dev.json; vec=$vecdir/parity/dev.safetensors ;;
    salad) cfg=$vecdir/parity/dev.json; vec=$vecdir/parity/dev.safetensors ;;
    magma) cfg=$vecdir/parity/dev.json; vec=$vecdir/parity/dev.safetensors ;;
  esac
  local flags=()
  [ "$autocast" = bf16 ] && flags=(--bf16)
  step "parity_${net}_$autocast" 300 "$BIN" parity --network "$net" --vectors "$vec" --config "$cfg" \
    --device "$DEV" "${flags[@]}" --tolerance "$tol" --json "$PARTS/parity_${net}_dev_$autocast.json"
}
# float32 for all four; bf16 autocast where the references use it (the VGGT
# and VGGT-Omega aggregators; SALAD and MAGMA run in float32 in recon.py).
for autocast in none bf16; do
  tol=1e-4
  [ "$autocast" = bf16 ] && tol=5e-2
  parity vggt $autocast $tol scripts/make_vggt_vectors.py --reference "$REFS/vggt"
  parity vggt-omega $autocast $tol scripts/make_vggt_omega_vectors.py --reference "$REFS/vggt_omega"
  [ "$autocast" = bf16 ] && continue
  parity salad $autocast $tol scripts/make_salad_vectors.py --salad "$REFS/salad" --dinov2 "$REFS/dinov2"
  parity magma $autocast $tol scripts/make_magma_vectors.py --magist3r "$REFS/magist3r" --vggt-omega "$REFS/vggt_omega" \
    --dev-only
done

# 3. Speed and memory, ours and the reference's, same device, same run. On a
# GPU: the released widths, 2 warm-up runs, 5 timed. With --cpu: 2 blocks, 2
# frames, small images, 1 timed run (the plumbing, not a figure).
if [ "$MODE" = cuda ]; then
  VGGT_CFG="" OMEGA_CFG="" FRAMES=10 VH=392 VW=518 OH=368 OW=480 WARM=2 REP=5 SAL_N=8 MR=6 MV=10
else
  echo '{"config": {"depth": 1, "patch_embed_depth": 1, "camera_trunk_depth": 1, "dpt_intermediate_layer_idx": [0, 0, 0, 0]}}' >"$SCRATCH/vggt_small.json"
  echo '{"depth": 1, "register_attention_block_indices": [], "cached_layer_indices": [0], "patch_embed": {"depth": 1}, "dense_head": {"intermediate_layer_idx": [0, 0, 0, 0]}}' >"$SCRATCH/omega_small.json"
  VGGT_CFG=$SCRATCH/vggt_small.json OMEGA_CFG=$SCRATCH/omega_small.json FRAMES=2 VH=140 VW=182 OH=128 OW=160
  WARM=0 REP=1 SAL_N=1 MR=1 MV=1
fi
vcfg=() ocfg=()
[ -n "$VGGT_CFG" ] && vcfg=(--config "$VGGT_CFG")
[ -n "$OMEGA_CFG" ] && ocfg=(--config "$OMEGA_CFG")
th=()
[ "$THREADS" != 0 ] && th=(--threads "$THREADS")
step bench_vggt_magist3r 240 "$BIN" vggt-bench "${vcfg[@]}" --frames $FRAMES --height $VH --width $VW --device $DEV \
  "${th[@]}" --warmup $WARM --repeat $REP --json "$PARTS/bench_vggt_magist3r.json"
# The reference's bench builds VGGT-1B when given no configuration: an empty one.
[ -n "$VGGT_CFG" ] || { echo '{}' >"$SCRATCH/vggt_1b.json"; VGGT_CFG=$SCRATCH/vggt_1b.json; }
step bench_vggt_reference 300 "$PY" scripts/make_vggt_vectors.py --reference "$REFS/vggt" --bench "$VGGT_CFG" \
  --frames $FRAMES --height $VH --width $VW --device $DEV --autocast bf16 --threads $REF_THREADS --warmup $WARM \
  --repeat $REP --json "$PARTS/bench_vggt_reference.json"
step bench_vggt-omega_magist3r 240 "$BIN" vggt-omega-bench "${ocfg[@]}" --frames $FRAMES --height $OH --width $OW \
  --device $DEV "${th[@]}" --warmup $WARM --repeat $REP --json "$PARTS/bench_vggt-omega_magist3r.json"
step bench_vggt-omega_reference 300 "$PY" scripts/bench_vggt_omega_reference.py --reference "$REFS/vggt_omega" \
  "${ocfg[@]}" --frames $FRAMES --height $OH --width $OW --device $DEV --threads $REF_THREADS --warmup $WARM \
  --repeat $REP --json "$PARTS/bench_vggt-omega_reference.json"
step bench_salad_magist3r 180 "$BIN" salad-bench --images $SAL_N --device $DEV "${th[@]}" --warmup $WARM \
  --repeat $REP --json "$PARTS/bench_salad_magist3r.json"
step bench_salad_reference 240 "$PY" scripts/make_salad_vectors.py --salad "$REFS/salad" --dinov2 "$REFS/dinov2" \
  --bench $SAL_N --device $DEV --threads $REF_THREADS --warmup $WARM --repeat $REP \
  --json "$PARTS/bench_salad_reference.json"
step bench_magma_magist3r 180 "$BIN" magma-bench --refs $MR --views $MV --device $DEV "${th[@]}" --warmup $WARM \
  --repeat $REP --json "$PARTS/bench_magma_magist3r.json"
step bench_magma_reference 240 "$PY" scripts/make_magma_vectors.py --magist3r "$REFS/magist3r" \
  --vggt-omega "$REFS/vggt_omega" --bench --bench-refs $MR --bench-views $MV --device $DEV \
  --threads $REF_THREADS --warmup $WARM --repeat $REP --json "$PARTS/bench_magma_reference.json"

# 4. The learned front end (VGGT-Omega windows + SALAD per window), one
# network shared by the agents.
for agents in 2 8; do
  rounds=3
  [ "$MODE" = cpu ] && rounds=1
  step "frontend_$agents" 240 "$BIN" frontend-bench "${ocfg[@]}" --agents $agents --window $FRAMES \
    --stride $((FRAMES / 2)) --height $OH --width $OW --device $DEV "${th[@]}" --rounds $rounds \
    --json "$PARTS/frontend_$agents.json"
  # The same with every agent's window in one forward pass (faster where the
  # GPU is not full with one window; this is the measurement).
  step "frontend_${agents}_batched" 240 "$BIN" frontend-bench "${ocfg[@]}" --agents $agents --window $FRAMES \
    --stride $((FRAMES / 2)) --height $OH --width $OW --device $DEV "${th[@]}" --rounds $rounds --batch-agents \
    --json "$PARTS/frontend_${agents}_batched.json"
done

"$PY" scripts/device_check_report.py "$PARTS" "$DEST/device_check.json" --mode "$MODE"
rc=$?
echo "device_check: $(($(date +%s) - T0)) s in all; results in $DEST/device_check.json" >&2
exit $rc
