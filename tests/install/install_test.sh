#!/usr/bin/env bash
# Installs a build into a temporary prefix and uses it from outside the
# source tree, as a user of the install would: the main job (the paper's
# closed-loop case, HDF5 and its plot) with the installed binary, cases and
# scripts; the version in --version and in the file; the man page; the bash
# completion; and a program of its own built against find_package(tethersim).
#   install_test.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build="$(realpath "$1")" src="$(realpath "$2")"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
fail() { echo "install_test: $*" >&2; exit 1; }
prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" > "$work/install.log"
cd "$work"  # nothing below may reach into the source or build tree
bin="$prefix/bin/tethersim" share="$prefix/share/tethersim"
[[ -x "$bin" ]] || fail "no bin/tethersim"
version="$("$bin" --version)"
[[ "$version" =~ ^[0-9]+\.[0-9]+\.[0-9]+(\+git\.[0-9a-f]{12}(-dirty)?| \(no git\))$ ]] || fail "version '$version'"

"$bin" run "$share/cases/paper_closed_loop.toml" -o run.h5 --json > run.json
/usr/bin/python3 "$share/scripts/plot_run.py" run.h5 -o run.png
[[ -s run.png ]] || fail "no plot"
/usr/bin/python3 - "$version" <<'PY' || fail "the run file's version or Fig. 4 peak"
import json, sys, h5py
f = h5py.File("run.h5", "r")
v = f.attrs["tethersim_version"]
v = v.decode() if isinstance(v, bytes) else v
assert v == sys.argv[1], (v, sys.argv[1])
j = json.load(open("run.json"))
# The installed binary runs the paper's Fig. 4 case: its first tension peak
# is the one the validation suite checks in the source tree (40 N class).
assert 20.0 < j["peak_tension_N"] < 80.0, j["peak_tension_N"]
PY

# The man page: generated from the binary, so every subcommand and key is in it.
man_page="$prefix/share/man/man1/tethersim.1.gz"
[[ -f "$man_page" ]] || fail "no man page"
MANWIDTH=100 man -l "$man_page" > man.txt 2>/dev/null || zcat "$man_page" > man.txt
for w in sweep merge linearize "tether.segments" "controller.outer_gain" "Exit status"; do
  grep -q -- "$w" man.txt || fail "man page lacks '$w'"
done

# Bash completion: subcommands, options of a subcommand, case keys after --set.
comp="$prefix/share/bash-completion/completions/tethersim"
complete_words() { bash -c "source '$comp'; COMP_WORDS=($1); COMP_CWORD=$2; _tethersim; printf '%s\n' \"\${COMPREPLY[@]}\""; }
complete_words "tethersim sw" 1 | grep -qx sweep || fail "completion of 'sw'"
complete_words "tethersim sweep --res" 2 | grep -qx -- --resume || fail "completion of 'sweep --res'"
complete_words "tethersim run x.toml --set tether.seg" 4 | grep -qx "tether.segments=" || fail "completion of a key"

# A program of the user's own against the installed package config.
mkdir -p consumer
cat > consumer/CMakeLists.txt <<'CM'
cmake_minimum_required(VERSION 3.20)
project(consumer CXX)
find_package(tethersim 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE tethersim::core)
CM
cat > consumer/main.cpp <<'CPP'
#include <cstdio>
#include "tethersim/io/case_reader.hpp"
#include "tethersim/numerics/simulation.hpp"
#include "tethersim/version.hpp"
int main(int argc, char** argv) {
  const tethersim::Case c = tethersim::read_case(argv[1], {});
  const tethersim::RunResult r = tethersim::simulate(c, {});
  std::printf("%s %.17g\n", tethersim::version(), r.metrics.peak_tension_N);
  return argc == 2 ? 0 : 1;
}
CPP
cmake -S consumer -B consumer/build -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release > consumer.log 2>&1 ||
  { cat consumer.log; fail "find_package(tethersim) failed"; }
cmake --build consumer/build -j 2 >> consumer.log 2>&1 || { tail -30 consumer.log; fail "the consumer did not build"; }
read -r cv cpeak < <(consumer/build/consumer "$share/cases/paper_closed_loop.toml")
[[ "$cv" == "$version" ]] || fail "the library says '$cv', the binary '$version'"
/usr/bin/python3 -c "import json,sys; j=json.load(open('run.json')); sys.exit(0 if float(sys.argv[1]) == j['peak_tension_N'] else 1)" "$cpeak" ||
  fail "tethersim::core gives peak $cpeak, the CLI $(grep -o '"peak_tension_N": [^,]*' run.json)"
# The Python module, when the build made one, from the prefix's dist-packages.
if compgen -G "$prefix/lib/python3/dist-packages/tethersim*.so" > /dev/null; then
  PYTHONPATH="$prefix/lib/python3/dist-packages" /usr/bin/python3 -c "
import sys, tethersim
r = tethersim.run(tethersim.read_case(sys.argv[1], {'simulation.t_end': 2.0}))
assert tethersim.__version__ == sys.argv[2], tethersim.__version__
assert r['series']['tether/tension_drum'].shape[0] == 201
" "$share/cases/paper_closed_loop.toml" "$version" || fail "the installed Python module"
  [[ -f "$prefix/lib/python3/dist-packages/tethersim.pyi" ]] || fail "no type stubs"
fi
echo "install_test: ok ($version; installed into a temporary prefix, run, plotted, man, completion, find_package)"
