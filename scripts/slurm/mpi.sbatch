#!/usr/bin/env bash
# A campaign over MPI ranks in one Slurm job (tethersim built with
# -DTETHERSIM_MPI=ON):
#   sbatch --ntasks=R --cpus-per-task=C mpi.sbatch CAMPAIGN.toml OUT.h5 [TETHERSIM]
# R ranks of C OpenMP threads each; rank 0 hands out samples, gathers the
# results and alone writes OUT.h5 (checkpoint OUT.h5.partial). Resubmitting
# the job resumes the checkpoint, on any number of ranks.
#SBATCH --job-name=tethersim-mpi
#SBATCH --output=%x-%j.log
set -euo pipefail
campaign="$1"; out="$2"; bin="${3:-tethersim}"
ranks="${SLURM_NTASKS:?submit with sbatch --ntasks=R}"
threads="${SLURM_CPUS_PER_TASK:-1}"
if [[ -f "$out" ]]; then echo "$out is complete"; exit 0; fi
resume=(); [[ -f "$out.partial" ]] && resume=(--resume)
# One rank per task, its threads free on the task's cores.
exec mpirun -np "$ranks" --map-by "slot:PE=$threads" --bind-to core "$bin" sweep "$campaign" -o "$out" \
  --threads "$threads" "${resume[@]}"
