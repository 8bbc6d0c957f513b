#!/usr/bin/env bash
# False links on look-alike scenes: two rooms with the same size, furniture and
# textures, one agent in each, walks that share no route (as the e2e test
# MultiAgent.LookAlikeRoomsDoNotProduceAFalseMerge). For each variant (a
# quoted list of `magist3r run` options) runs scene seeds 11, 1, 2, 3, 8 under the
# mild and vggt-like sources and prints per run whether agent_1 was linked and
# at which joint ATE (a link above 15 cm is a false one), the verified
# inter-agent loops and the links the free-space check refused. First, per
# seed, whether the ground truth tells the two rooms apart at all.
#
#   bash scripts/look_alike_check.sh [--work DIR] [--seeds "11 1 2 3 8"] [VARIANT ...]
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${MAGIST3R_BIN:-$PWD/build/magist3r}
W=/tmp/magist3r_look_alike SEEDS="11 1 2 3 8"
while (($#)); do
  case "$1" in
    --work) W=$2; shift 2 ;;
    --seeds) SEEDS=$2; shift 2 ;;
    *) break ;;
  esac
done
VARIANTS=("$@")
[ ${#VARIANTS[@]} -gt 0 ] || VARIANTS=("")
mkdir -p "$W/scenes"
for seed in $SEEDS; do
  scene="$W/scenes/look_alike_$seed"
  [ -f "$scene/gt_points.ply" ] || "$BIN" simulate --scene apartment --rooms 2 --agents 2 --frames 450 --overlap 0 \
    --look-alike --seed "$seed" --width 320 --height 180 --quiet --out "$scene" >"$scene.sim.log" 2>&1
done
# Whether the walks could tell the two rooms apart at all (overlap.json
# "look_alike", from the ground truth: synthetic/covisibility.h). A link on a
# scene that is not distinguishable is no fault of the linking.
for seed in $SEEDS; do
  python3 - "$W/scenes/look_alike_$seed/overlap.json" "$seed" <<'PY'
import json, sys
la = json.load(open(sys.argv[1])).get("look_alike")
if not la:
    print(f"seed {sys.argv[2]:>2}: ground-truth contrast not in overlap.json (simulated by an older binary)")
else:
    p = la["pairs"][0]
    print(f"seed {sys.argv[2]:>2}: the ground truth tells the rooms apart: {'yes' if p['distinguishable'] else 'NO'} "
          f"(worst frame {100 * p['worst_view']:.0f} %, pooled {100 * p['contradiction']:.1f} % of the samples "
          f"contradict the false hypothesis)")
PY
done
i=0
for v in "${VARIANTS[@]}"; do
  i=$((i + 1))
  false_links=0 links=0 runs=0 errors=0
  mkdir -p "$W/v$i"
  for seed in $SEEDS; do
    for preset in mild vggt-like; do
      out="$W/v$i/${seed}_$preset"
      rm -rf "$out"
      # shellcheck disable=SC2086
      "$BIN" run --dataset "$W/scenes/look_alike_$seed" --out "$out" --quiet --sim-preset "$preset" $v \
        >"$out.log" 2>&1 || true
      line=$(python3 - "$out" <<'PY'
import json, os, sys
out = sys.argv[1]
try:
    run = json.load(open(os.path.join(out, "run.json")))
    m = json.load(open(os.path.join(out, "metrics.json")))
except Exception as e:
    print("error", str(e)[:80]); sys.exit()
linked = run["agents"]["agent_1"]["in_world"]
ate = m["joint"]["ate_rmse_cm"] if m.get("joint") else float("nan")
loops = [l for l in run["server"].get("loops", []) if l["query"][0] != l["candidate"][0]]
verified = sum(1 for l in loops if l.get("verified"))
refused = run["server"].get("refused_links", 0)
print(f"{'linked' if linked else 'apart'} {ate:.2f} {verified} {refused}")
PY
)
      runs=$((runs + 1))
      read -r state ate verified refused <<<"$line"
      [ "$state" = error ] && errors=$((errors + 1))
      if [ "$state" = linked ]; then
        links=$((links + 1))
        python3 -c "import sys; sys.exit(0 if float('$ate') > 15 else 1)" && false_links=$((false_links + 1))
      fi
      printf '%-40s seed %2s %-9s %s\n' "${v:-(defaults)}" "$seed" "$preset" "$line"
    done
  done
  printf '%-40s %d runs: %d linked, %d false links (joint ATE > 15 cm), %d failed runs\n' "${v:-(defaults)}" "$runs" \
    "$links" "$false_links" "$errors"
done
