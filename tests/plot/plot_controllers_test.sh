#!/usr/bin/env bash
# The controllers plot script draws the loss probabilities and the kept run
# of a small two-variant campaign (faults and nominal), prints the table with
# the paired difference, and refuses a campaign file without variants.
set -euo pipefail
bin="$1"; root="$2"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
for kind in faults nominal; do
  noise=0.0; [[ $kind == faults ]] && noise=0.3
  cat > "$work/$kind.toml" <<TOML
[campaign]
case = "$root/cases/paper_closed_loop.toml"
samples = 3
seed = 5
models = ["single_spring", "lumped"]
lumped_segments = 4
keep_runs = 1
set = ["simulation.t_end=3", "controller.sample_rate_hz=200", "sensors.tension_noise_std=$noise"]
[[variant]]
name = "paper"
[[variant]]
name = "extended"
set = ["controller.kp=0.1", "controller.ki=20", "controller.reference_filter=0.2"]
[[dispersion]]
key = "target.velocity[0]"
distribution = "uniform"
min = -2.5
max = -1.5
TOML
  "$bin" sweep "$work/$kind.toml" -o "$work/$kind.h5" --threads 2 --quiet
done
/usr/bin/python3 "$root/scripts/plot_controllers.py" "$work/faults.h5" "$work/nominal.h5" -o "$work/c.png" > "$work/table.md"
p="$work/c.png"
[[ "$(head -c 8 "$p" | od -An -tx1 | tr -d ' \n')" == "89504e470d0a1a0a" ]] || { echo "not a PNG: $p"; exit 1; }
(( $(stat -c %s "$p") > 20000 )) || { echo "PNG too small: $p"; exit 1; }
# Header, rule, and 2 files x 2 models x 2 variants.
(( $(wc -l < "$work/table.md") == 10 )) || { cat "$work/table.md"; echo "table rows"; exit 1; }
# The files' labels: each campaign's name, or --labels.
grep -q "| faults | lumped | extended |" "$work/table.md" || { cat "$work/table.md"; exit 1; }
grep -q "| nominal | single_spring | paper |" "$work/table.md" || { cat "$work/table.md"; exit 1; }
/usr/bin/python3 "$root/scripts/plot_controllers.py" "$work/faults.h5" "$work/nominal.h5" -o "$work/c.png" \
    --labels "sensor faults,nominal sensors" > "$work/table.md"
grep -q "| sensor faults | lumped | extended |" "$work/table.md" || { cat "$work/table.md"; exit 1; }
grep -q "| nominal sensors | single_spring | paper |" "$work/table.md" || { cat "$work/table.md"; exit 1; }
if /usr/bin/python3 "$root/scripts/plot_controllers.py" "$work/faults.h5" "$work/nominal.h5" -o "$work/c.png" \
    --labels "one" > /dev/null 2>&1; then echo "a label short accepted"; exit 1; fi
# --horizons adds a table of P(lost by T). A braked drum without control
# (variant "braked") leaves the single spring k = EA/l = 325 N/m between the
# bodies: the tension falls to zero half a period after capture,
# pi sqrt(m1 m2 / ((m1 + m2) k)) = 1.70 s, whatever the closing speed, so
# every braked draw is lost between 1.6 and 1.8 s and none of the paper's
# is lost within 3 s. At T = t_end the table gives the first table's P(lost).
sed -e 's/name = "extended"/name = "braked"/' \
    -e 's/^set = \["controller.kp=0.1".*$/set = ["controller.enabled=false", "drum.brake=true"]/' \
    "$work/faults.toml" > "$work/braked.toml"
grep -q 'drum.brake=true' "$work/braked.toml" || { cat "$work/braked.toml"; echo "braked campaign"; exit 1; }
"$bin" sweep "$work/braked.toml" -o "$work/braked.h5" --threads 2 --quiet
/usr/bin/python3 "$root/scripts/plot_controllers.py" "$work/braked.h5" -o "$work/b.png" --horizons 0,1.6,1.8,3 \
  > "$work/h.md"
(( $(wc -l < "$work/h.md") == 13 )) || { cat "$work/h.md"; echo "horizon table rows"; exit 1; }
for m in single_spring lumped; do
  for v in paper braked; do
    total="$(awk -F'|' -v m=" $m " -v v=" $v " 'NR > 2 && NR <= 6 && $3 == m && $4 == v { split($5, a, " "); print a[1] }' "$work/h.md")"
    by="$(awk -F'|' -v m=" $m " -v v=" $v " 'NR > 9 && $3 == m && $4 == v { for (i = 5; i <= 8; ++i) { split($i, a, " "); printf "%s ", a[1] } }' "$work/h.md")"
    want="0.000 0.000 0.000 0.000 "; [[ $v == braked ]] && want="0.000 0.000 1.000 1.000 "
    [[ "$by" == "$want" && "$total" == "$(echo "$by" | awk '{ print $4 }')" ]] ||
      { cat "$work/h.md"; echo "horizons, $m $v: '$by' (want '$want'), P(lost) $total"; exit 1; }
  done
done
for bad in "x" "-1" "4"; do
  set +e
  /usr/bin/python3 "$root/scripts/plot_controllers.py" "$work/braked.h5" -o "$work/x.png" --horizons "$bad" \
    > /dev/null 2> "$work/err"
  code=$?
  set -e
  (( code == 2 )) && grep -q "^plot_controllers.py: --horizons" "$work/err" ||
    { cat "$work/err"; echo "horizons '$bad': exit $code"; exit 1; }
done
# A campaign without variants is refused with exit 2 and a message.
sed -e '/^\[\[variant\]\]/,/^set = \["controller.kp/d' "$work/nominal.toml" > "$work/plain.toml"
"$bin" sweep "$work/plain.toml" -o "$work/plain.h5" --threads 2 --quiet
set +e
/usr/bin/python3 "$root/scripts/plot_controllers.py" "$work/plain.h5" -o "$work/x.png" 2> "$work/err"
code=$?
set -e
(( code == 2 )) && grep -q "without\|with \[\[variant\]\]" "$work/err" || { cat "$work/err"; echo "plain campaign: exit $code"; exit 1; }
echo "plot_controllers_test: ok"
