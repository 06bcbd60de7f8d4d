#!/usr/bin/env bash
# The version provenance script (cmake/tethersim_version.cmake) on the three
# trees a build meets: a source archive without git, a clean checkout, and
# a checkout with an uncommitted change to a tracked file.
#   version_test.sh SOURCE_DIR
set -euo pipefail
src="$(realpath "$1")"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
fail() { echo "version_test: $*" >&2; exit 1; }
gen() { cmake -DSOURCE_DIR="$1" -DOUTPUT="$work/v.hpp" -DRELEASE=1.2.3 -P "$src/cmake/tethersim_version.cmake"
        sed -n 's/^#define TETHERSIM_BUILD_VERSION "\(.*\)"$/\1/p' "$work/v.hpp"; }
mkdir "$work/archive" && echo x > "$work/archive/f"
[[ "$(gen "$work/archive")" == "1.2.3 (no git)" ]] || fail "archive: $(gen "$work/archive")"
git init -q "$work/repo"
echo a > "$work/repo/f"
git -C "$work/repo" add f
git -C "$work/repo" -c user.name=t -c user.email=t@t commit -qm one
commit="$(git -C "$work/repo" rev-parse --short=12 HEAD)"
[[ "$(gen "$work/repo")" == "1.2.3+git.$commit" ]] || fail "clean: $(gen "$work/repo")"
echo untracked > "$work/repo/new"  # untracked files do not make a build dirty
[[ "$(gen "$work/repo")" == "1.2.3+git.$commit" ]] || fail "untracked: $(gen "$work/repo")"
echo b > "$work/repo/f"
[[ "$(gen "$work/repo")" == "1.2.3+git.$commit-dirty" ]] || fail "dirty: $(gen "$work/repo")"
echo "version_test: ok (no git, +git.$commit, -dirty)"
