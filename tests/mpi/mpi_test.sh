#!/usr/bin/env bash
# MPI campaigns (build with -DTETHERSIM_MPI=ON), on loopback with
# oversubscription: one case per call, named by the first argument.
#   mpi_test.sh CASE TETHERSIM SOURCE_DIR
# CASE: two_ranks_equal_one_process | resume_with_other_rank_counts |
#       lost_rank_keeps_checkpoint | rank0_error_ends_every_rank
set -euo pipefail
case_name="$1" bin="$(realpath "$2")" src="$(realpath "$3")"
same="$src/scripts/h5_same.py"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
fail() { echo "mpi_test $case_name: $*" >&2; exit 1; }
mpi() { local np="$1"; shift; timeout 300 mpirun -np "$np" "$bin" "$@"; }
# Finished samples in a checkpoint (0 while there is none yet, or while
# check cannot read it: under pipefail its exit status would end the script
# without a message).
done_in() { { "$bin" check "$1" --json 2>/dev/null || true; } | /usr/bin/python3 -c "
import json, sys
try:
    print(int(json.load(sys.stdin)['samples_done']))
except Exception:
    print(0)"; }

# Both models, a grid and a dispersion, kept runs: what a campaign file holds.
campaign() {  # campaign FILE SAMPLES T_END SEGMENTS
  cat > "$1" <<TOML
[campaign]
case = "$src/cases/paper_closed_loop.toml"
samples = $2
seed = 17
models = ["single_spring", "lumped"]
lumped_segments = $4
keep_runs = 2
set = ["simulation.t_end=$3"]
[[dispersion]]
key = "target.mass"
distribution = "uniform"
min = 80.0
max = 120.0
[[grid]]
key = "controller.outer_gain"
values = [10.0, 20.0]
TOML
}

# Starts `mpirun -np NP sweep long.toml -o OUT` in the background and
# waits until its checkpoint holds at least K finished samples.
start_and_wait() {  # NP OUT K [extra sweep args]
  local np="$1" out="$2" k="$3"
  shift 3
  mpirun -np "$np" "$bin" sweep long.toml -o "$out" --threads 1 --checkpoint-interval 0 --quiet "$@" \
    > "$out.stdout" 2> "$out.stderr" &
  job=$!
  for _ in $(seq 600); do
    (( $(done_in "$out.partial") >= k )) && return 0
    kill -0 "$job" 2>/dev/null || fail "the sweep ended before $k samples were in its checkpoint: $(cat "$out.stderr")"
    sleep 0.1
  done
  fail "no checkpoint with $k samples after 60 s"
}

case "$case_name" in
two_ranks_equal_one_process)
  campaign c.toml 6 4 5
  "$bin" sweep c.toml -o one.h5 --threads 2 --quiet
  mpi 2 sweep c.toml -o two.h5 --threads 1 --quiet
  "$same" one.h5 two.h5 --label "2 ranks against 1 process"
  mpi 3 sweep c.toml -o three.h5 --threads 2 --quiet --json > three.json
  "$same" one.h5 three.h5 --label "3 ranks x 2 threads against 1 process"
  grep -q '"ranks": 3' three.json || fail "--json does not say 3 ranks: $(cat three.json)"
  ;;
resume_with_other_rank_counts)
  campaign long.toml 40 40 30
  "$bin" sweep long.toml -o one.h5 --threads 2 --quiet
  # 2 ranks, interrupted; resumed on 3 ranks, interrupted; finished by one process.
  start_and_wait 2 r.h5 3
  kill -INT "$job"
  rc=0; wait "$job" || rc=$?
  [[ $rc -ne 0 ]] || fail "an interrupted sweep exited 0"
  grep -q "resumes with --resume" r.h5.stderr || fail "no resume hint: $(cat r.h5.stderr)"
  first=$(done_in r.h5.partial)
  (( first > 0 && first < 80 )) || fail "checkpoint after the interrupt holds $first of 80 samples"
  start_and_wait 3 r.h5 $((first + 2)) --resume
  kill -INT "$job"
  wait "$job" || true
  if [[ ! -e r.h5.partial && -e r.h5 ]]; then
    second=80  # the resume finished its last samples before the interrupt reached it
  else
    second=$(done_in r.h5.partial)
  fi
  (( second > first )) || fail "the 3-rank resume added nothing ($first then $second): $(ls -l; cat r.h5.stderr)"
  [[ ! -e r.h5.partial ]] || "$bin" sweep long.toml -o r.h5 --threads 2 --resume --quiet
  [[ ! -e r.h5.partial ]] || fail "checkpoint left after the campaign completed"
  "$same" one.h5 r.h5 --label "2 ranks, then 3, then 1 process against 1 process"
  # A one-process checkpoint finished by 2 ranks.
  "$bin" sweep long.toml -o p.h5 --threads 1 --checkpoint-interval 0 --quiet &
  job=$!
  for _ in $(seq 600); do (( $(done_in p.h5.partial) >= 3 )) && break; sleep 0.1; done
  kill -INT "$job"
  wait "$job" || true
  [[ -e p.h5.partial ]] || fail "no one-process checkpoint"
  mpi 2 sweep long.toml -o p.h5 --threads 1 --resume --quiet
  "$same" one.h5 p.h5 --label "1 process, then 2 ranks against 1 process"
  ;;
lost_rank_keeps_checkpoint)
  campaign long.toml 40 40 30
  "$bin" sweep long.toml -o one.h5 --threads 2 --quiet
  start_and_wait 2 l.h5 3
  # The rank-1 process: the newer of the two tethersim processes of this sweep.
  victim=$(pgrep -n -f "^$bin sweep long.toml -o l.h5")
  kill -9 "$victim"
  rc=0; wait "$job" || rc=$?
  [[ $rc -ne 0 ]] || fail "a sweep that lost a rank exited 0"
  grep -q "rank 1" l.h5.stderr || fail "the message does not name the lost rank: $(cat l.h5.stderr)"
  grep -q "resumes with --resume" l.h5.stderr || fail "no resume hint: $(cat l.h5.stderr)"
  [[ ! -e l.h5 ]] || fail "a campaign file was written for an incomplete campaign"
  kept=$(done_in l.h5.partial)
  (( kept >= 3 )) || fail "checkpoint holds $kept samples after the loss"
  "$bin" sweep long.toml -o l.h5 --threads 2 --resume --quiet
  "$same" one.h5 l.h5 --label "lost rank, resumed, against 1 process"
  ;;
rank0_error_ends_every_rank)
  campaign c.toml 2 4 5
  rc=0; mpi 2 sweep c.toml -o none.h5 --resume 2> err.txt || rc=$?
  [[ $rc -ne 0 && $rc -ne 124 ]] || fail "expected a prompt failure, exit $rc"
  [[ $(grep -c "no checkpoint" err.txt) -eq 1 ]] || fail "the error should be printed once: $(cat err.txt)"
  rc=0; mpi 2 sweep c.toml -o /dev/null 2> err.txt || rc=$?
  [[ $rc -ne 0 && $rc -ne 124 ]] || fail "expected a prompt failure for -o /dev/null, exit $rc"
  grep -q "not a regular file" err.txt || fail "$(cat err.txt)"
  ;;
*)
  fail "unknown case"
  ;;
esac
echo "mpi_test $case_name: ok"
