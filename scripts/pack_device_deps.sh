#!/usr/bin/env bash
# What scripts/device_check.sh needs on a GPU machine that has a CUDA torch but
# no network and none of Debian's -dev packages, packed into device_deps/ (an
# ignored folder: it travels with the tree, it is never committed):
#   device_deps/headers/  Eigen, nlohmann/json and CLI11 (header-only), copied
#                         from this machine's /usr/include (scripts/setup.sh
#                         installs them)
#   device_deps/refs/     the reference implementations, imported by the
#                         vector and benchmark scripts, never modified:
#                         vggt (facebookresearch/vggt 44b3afb), vggt_omega,
#                         salad, dinov2, magist3r (ZoranGong/magist3r)
#
#   bash scripts/pack_device_deps.sh [--ref NAME=CHECKOUT ...]
# --ref copies an existing checkout (a folder, or a bare git directory whose
# HEAD is used); without it a reference is cloned from GitHub.
set -euo pipefail
cd "$(dirname "$0")/.."
D=device_deps
declare -A URL=(
  [vggt]=https://github.com/facebookresearch/vggt
  [vggt_omega]=https://github.com/facebookresearch/vggt-omega
  [salad]=https://github.com/serizba/salad
  [dinov2]=https://github.com/facebookresearch/dinov2
  [magist3r]=https://github.com/ZoranGong/magist3r
)
declare -A COMMIT=([vggt]=44b3afb)
declare -A FROM=()
while (($#)); do
  case "$1" in
    --ref) FROM[${2%%=*}]=${2#*=}; shift 2 ;;
    *) echo "pack_device_deps.sh: unknown argument '$1' (see the header of $0)" >&2; exit 2 ;;
  esac
done
for name in "${!FROM[@]}"; do
  [ -n "${URL[$name]:-}" ] || { echo "pack_device_deps.sh: --ref: unknown reference '$name' (${!URL[*]})" >&2; exit 2; }
done

mkdir -p "$D/headers" "$D/refs"
for h in eigen3 nlohmann CLI; do
  [ -d "/usr/include/$h" ] || { echo "pack_device_deps.sh: /usr/include/$h is missing (run scripts/setup.sh)" >&2; exit 1; }
  rm -rf "${D:?}/headers/$h"
  cp -r "/usr/include/$h" "$D/headers/$h"
done

for name in "${!URL[@]}"; do
  dst="$D/refs/$name"
  rm -rf "$dst"
  src=${FROM[$name]:-}
  if [ -n "$src" ] && [ -d "$src/objects" ]; then  # a bare git directory
    mkdir -p "$dst"
    git --git-dir="$src" archive "${COMMIT[$name]:-HEAD}" | tar -x -C "$dst"
  elif [ -n "$src" ]; then
    cp -r "$src" "$dst"
    rm -rf "$dst/.git"
  else
    git clone --quiet "${URL[$name]}" "$dst"
    [ -z "${COMMIT[$name]:-}" ] || git -C "$dst" checkout --quiet "${COMMIT[$name]}"
    rm -rf "$dst/.git"
  fi
  # Only the Python sources travel (64 MiB for the whole tree).
  find "$dst" -type f ! -name '*.py' ! -name '*.txt' ! -name '*.yaml' ! -name '*.json' -delete
  find "$dst" -type d -empty -delete
done
du -sh "$D"/* >&2
echo "pack_device_deps.sh: wrote $D (carry it to the GPU machine with the tree)" >&2
