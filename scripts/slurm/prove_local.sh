#!/usr/bin/env bash
# Proves the Slurm recipe on a one-node Slurm started here: munge and
# slurmctld/slurmd on localhost with a slurm.conf of our own (Debian
# slurm-wlm and munge, installed if missing; needs root). Submits a small
# campaign as a 3-task array plus the merge job, waits, and compares the
# merged file with a one-process run of the same campaign, dataset for
# dataset. With a second binary built with -DTETHERSIM_MPI=ON it also runs
# scripts/slurm/mpi.sbatch on 2 tasks and compares that file too.
#   scripts/slurm/prove_local.sh [TETHERSIM] [TETHERSIM_MPI]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bin="$(realpath "${1:-$root/build/tethersim}")"
mpi_bin="${2:+$(realpath "$2")}"
[[ $(id -u) -eq 0 ]] || { echo "prove_local: needs root (munge and slurmd run as root here)" >&2; exit 2; }
for p in slurm-wlm munge; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" ||
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
done
work="$(mktemp -d)"
cleanup() {
  local pat="slurm(ctld|d) -f $work/slurm.conf"
  pkill -f "$pat" 2>/dev/null || true
  for _ in $(seq 20); do pgrep -f "$pat" >/dev/null || break; sleep 0.25; done
  pkill -9 -f "$pat" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
mkdir -p "$work/state" "$work/spool" /run/munge
# A munged that answers, or a new one.
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  pkill -x munged 2>/dev/null || true
  for _ in $(seq 20); do pgrep -x munged >/dev/null || break; sleep 0.5; done
  /usr/sbin/munged --force
  for _ in $(seq 20); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.5; done
fi
munge -n | unmunge >/dev/null || { echo "prove_local: munge does not work" >&2; exit 1; }
node="$(hostname -s)"
cat > "$work/slurm.conf" <<CONF
ClusterName=tethersim
SlurmctldHost=$node
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
AuthType=auth/munge
MpiDefault=none
ReturnToService=2
NodeName=$node NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=local Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$work/slurm.conf"
/usr/sbin/slurmctld -f "$SLURM_CONF"
/usr/sbin/slurmd -f "$SLURM_CONF"
for _ in $(seq 30); do sinfo -h -o %T 2>/dev/null | grep -qE "idle|mix" && break; sleep 1; done
if ! sinfo -h -o %T 2>/dev/null | grep -qE "idle|mix"; then
  echo "prove_local: the local node did not come up" >&2
  tail -5 "$work/slurmctld.log" "$work/slurmd.log" >&2
  exit 1
fi
sinfo -h -o "%P %D %T %c"

cat > "$work/campaign.toml" <<TOML
[campaign]
case = "$root/cases/paper_closed_loop.toml"
samples = 6
seed = 17
models = ["single_spring", "lumped"]
lumped_segments = 5
keep_runs = 2
set = ["simulation.t_end=4"]
[[dispersion]]
key = "target.mass"
distribution = "uniform"
min = 80.0
max = 120.0
[[grid]]
key = "controller.outer_gain"
values = [10.0, 20.0]
TOML
"$bin" sweep "$work/campaign.toml" -o "$work/single.h5" --threads 2 --quiet
cd "$work"
ids=$("$root/scripts/slurm/submit.sh" "$work/campaign.toml" "$work/merged.h5" 3 1 "$bin")
echo "prove_local: submitted $ids"
merge_id="${ids##* }"
for _ in $(seq 120); do
  squeue -h -j "$merge_id" 2>/dev/null | grep -q . || break
  sleep 1
done
[[ -f "$work/merged.h5" ]] || { echo "prove_local: no merged file"; cat "$work"/*.log 2>/dev/null | tail -20; exit 1; }
ls "$work/merged.shards"
"$root/scripts/h5_same.py" "$work/single.h5" "$work/merged.h5" --label "prove_local: the Slurm array + merge file against the one-process run"
if [[ -n "$mpi_bin" ]]; then
  # The MPI batch script: 2 tasks of 1 CPU, mpirun inside the allocation.
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
  mpi_id=$(sbatch --parsable --ntasks=2 --cpus-per-task=1 --output="$work/mpi-%j.log" \
           "$root/scripts/slurm/mpi.sbatch" "$work/campaign.toml" "$work/mpi.h5" "$mpi_bin")
  echo "prove_local: submitted MPI job $mpi_id"
  for _ in $(seq 120); do
    squeue -h -j "$mpi_id" 2>/dev/null | grep -q . || break
    sleep 1
  done
  [[ -f "$work/mpi.h5" ]] || { echo "prove_local: the MPI job wrote no file"; cat "$work"/mpi-*.log; exit 1; }
  grep -q "2 rank(s)" "$work"/mpi-*.log || { echo "prove_local: the MPI job did not run 2 ranks"; cat "$work"/mpi-*.log; exit 1; }
  "$root/scripts/h5_same.py" "$work/single.h5" "$work/mpi.h5" --label "prove_local: the 2-rank MPI job against the one-process run"
fi
