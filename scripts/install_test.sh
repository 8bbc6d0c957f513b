#!/usr/bin/env bash
# Installs the build (argument: the build folder) to a temporary prefix, moves the installed tree,
# and checks that the moved binary loads its data from beside itself, not from the source tree.
# Run by CTest (install_test).
set -euo pipefail
build=$(cd "${1:?usage: install_test.sh BUILD_DIR}" && pwd)
tmp=$(mktemp -d "${TMPDIR:-/tmp}/magist3r_install.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

cmake --install "$build" --prefix "$tmp/a" >/dev/null
test -x "$tmp/a/bin/magist3r"
test -f "$tmp/a/share/magist3r/orb_vocabulary.bin"
mv "$tmp/a" "$tmp/b"  # a moved install must still find its data

out=$(env -u MAGIST3R_VOCABULARY "$tmp/b/bin/magist3r" info)
echo "$out"
want="vocabulary $tmp/b/share/magist3r/orb_vocabulary.bin ("
if ! grep -qF -- "$want" <<<"$out" || ! grep -q "words)" <<<"$out"; then
  echo "install_test: the installed binary did not load $tmp/b/share/magist3r/orb_vocabulary.bin" >&2
  exit 1
fi
echo "install_test: ok"
