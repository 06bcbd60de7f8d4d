#!/usr/bin/env bash
# tethersim report as a reader sees it: headless Chromium loads the page,
# the test asserts on its DOM (every section, one rerun command per failed or
# lost sample, nothing loaded from elsewhere, no horizontal scroll at
# 1280 px), takes a screenshot and prints it to PDF. Without Chromium
# (scripts/install-deps.sh installs it with TETHERSIM_VIEW_DEPS=1) the test
# is skipped (exit 77).
set -euo pipefail
bin="$(realpath "$1")"; root="$2"
browser="$(command -v chromium || command -v chromium-browser || true)"
[[ -n "$browser" ]] || { echo "report_test: no chromium: skipped"; exit 77; }
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
# A failing command names its line (set -e alone ends the test silently).
trap 'echo "report_test: line $LINENO failed (exit $?)" >&2' ERR
# Variants, both models, lost runs (the open loop slackens at 1.7 s),
# failed runs (a step budget of 100) and invalid draws (negative masses).
cat > "$work/c.toml" <<TOML
# A report's test campaign: the open loop, two variants.
#
# Its second paragraph.
[campaign]
case = "$root/cases/paper_open_loop.toml"
samples = 12
seed = 3
models = ["single_spring", "lumped"]
lumped_segments = 4
keep = ["first:1", "lost"]
set = ["simulation.t_end=3"]
[[variant]]
name = "stiff"
set = ["tether.youngs_modulus=80e9"]
[[variant]]
name = "soft"
set = ["tether.youngs_modulus=40e9"]
[[dispersion]]
key = "target.mass"
distribution = "normal"
mean = 100.0
std = 80.0
[[dispersion]]
key = "simulation.max_steps"
distribution = "choice"
values = [100, 5000000]
TOML
"$bin" sweep "$work/c.toml" -o "$work/c.h5" --threads 2 --quiet
"$bin" report "$work/c.h5" -o "$work/report.html"
# Self-contained: no resource from elsewhere.
if grep -Eq '(src|href)=' "$work/report.html"; then echo "the report loads something"; exit 1; fi
run_browser() {
  timeout 120 "$browser" --headless --no-sandbox --disable-gpu --hide-scrollbars "$@" 2> "$work/browser.err" || {
    local rc=$?; echo "chromium exited $rc:"; grep -v dbus "$work/browser.err" | tail -20; return "$rc"; }
}
run_browser --window-size=1280,900 --dump-dom "file://$work/report.html" > "$work/dom.html"
grep -q 'data-ready="1"' "$work/dom.html" || { echo "the page did not load"; head -c 2000 "$work/dom.html"; exit 1; }
width=$(grep -o 'data-scroll-width="[0-9]*"' "$work/dom.html" | grep -o '[0-9]*')
(( width <= 1280 )) || { echo "the page scrolls sideways at 1280 px: $width px wide"; exit 1; }
for id in purpose outcomes metrics comparisons sensitivity samples provenance; do
  grep -q "<section id=\"$id\">" "$work/dom.html" || { echo "no section $id"; exit 1; }
done
grep -q "Its second paragraph." "$work/dom.html" || { echo "the campaign's purpose is missing"; exit 1; }
grep -q "<svg" "$work/dom.html" || { echo "no figure"; exit 1; }
# One rerun command per failed or lost run of each arm, from the file's own rows.
expected=$(/usr/bin/python3 - "$work/c.h5" <<'PY'
import sys, h5py
f = h5py.File(sys.argv[1])
n = 0
for arm in f.attrs["arms"].decode().split(","):
    lost = f[f"statistics/{arm}/loss"].attrs["lost_outcomes"].decode().split(",")
    names = f[f"samples/{arm}/outcome"].attrs["names"].decode().split(",")
    st, oc = f[f"samples/{arm}/status"][:], f[f"samples/{arm}/outcome"][:]
    n += sum(1 for s, o in zip(st, oc) if s != 0 or names[o] in lost)
print(n)
PY
)
got=$(grep -o 'class="rerun"' "$work/dom.html" | wc -l)
(( expected > 0 && got == expected )) || { echo "rerun commands: $got, failed or lost runs: $expected"; exit 1; }
# A command from the page reproduces its sample.
cmd=$(grep -o '<code class="rerun">[^<]*' "$work/dom.html" | sed -n '1{s/<code class="rerun">//; s/^tethersim //; p}')
(cd "$work" && "$bin" $cmd) 2> "$work/rerun.err" || { cat "$work/rerun.err"; exit 1; }
grep -q "reproduced bit for bit" "$work/rerun.err" || { cat "$work/rerun.err"; exit 1; }
# A screenshot at 1280 px and a PDF print.
run_browser --window-size=1280,2400 --screenshot="$work/report.png" "file://$work/report.html"
(( $(stat -c %s "$work/report.png") > 20000 )) || { echo "screenshot too small"; exit 1; }
run_browser --print-to-pdf="$work/report.pdf" "file://$work/report.html"
[[ "$(head -c 5 "$work/report.pdf")" == "%PDF-" ]] && (( $(stat -c %s "$work/report.pdf") > 10000 )) || {
  echo "no PDF"; exit 1; }
# Not a campaign file, and an output over the input: exit 2, nothing written.
set +e
"$bin" report "$root/cases/paper_open_loop.toml" -o "$work/x.html" 2>/dev/null; rc1=$?
"$bin" report "$work/c.h5" -o "$work/c.h5" 2>/dev/null; rc2=$?
set -e
(( rc1 == 2 && rc2 == 2 )) || { echo "bad inputs: exit $rc1, $rc2"; exit 1; }
[[ ! -e "$work/x.html" ]] || { echo "a report of a non-campaign was written"; exit 1; }
echo "report_test: ok"
