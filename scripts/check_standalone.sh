#!/usr/bin/env bash
# Fails if the build, the tests, the scripts or the docs refer to a folder outside the project
# (the `shared` folder beside the checkout that development machines and CI have and a user's
# clone does not). Every file the project needs is in it (data/, docs/). Run by CTest
# (standalone_check) and so by scripts/test.sh and .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."

# The patterns are split so that this file does not match itself.
SHARED='shared'
PATTERNS=(
  "\.\./${SHARED}([/\"' )]|$)"        # the folder beside the checkout, and paths in it
  "/work/${SHARED}"                   # the development machine's absolute path
  "${SHARED}/vggt_parity"             # the former parity vectors
  "${SHARED}/DESIGN"                  # the former design notes (now docs/design.md)
  "MAGIST3R_${SHARED^^}_DIR"          # the former compile definition
)
regex=$(IFS='|'; echo "${PATTERNS[*]}")

# Tracked and untracked-but-not-ignored files in a git checkout; every file otherwise (a tarball).
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t files < <(git ls-files --cached --others --exclude-standard)
else
  mapfile -t files < <(find . -path ./build -prune -o -path './build-*' -prune -o -path ./out -prune -o \
    -path ./.git -prune -o -type f -print | sed 's|^\./||')
fi

hits=()
for f in "${files[@]}"; do
  [ -f "$f" ] || continue
  [ "$f" = scripts/check_standalone.sh ] && continue
  # Text files only (grep -I skips binary data such as the parity vectors).
  if out=$(grep -IEn -- "$regex" "$f" 2>/dev/null); then
    while IFS= read -r line; do hits+=("$f:$line"); done <<<"$out"
  fi
done

if ((${#hits[@]})); then
  echo "check_standalone: these lines refer to files outside the project (a user's clone has no" >&2
  echo "'${SHARED}' folder beside it; ship what is needed under data/ or docs/):" >&2
  printf '  %s\n' "${hits[@]}" >&2
  exit 1
fi
echo "check_standalone: ${#files[@]} files, no reference outside the project"
