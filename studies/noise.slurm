#!/bin/bash
# The noise study as a Slurm job array: one shard per task, each on the task's cores.
# Resubmitting a failed or pre-empted task resumes its shard. When all are done:
#   homography-servo merge out/noise out/noise-shard*
#SBATCH --job-name=hs-noise
#SBATCH --array=1-10
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
homography-servo sweep studies/noise.toml --out "out/noise-shard$SLURM_ARRAY_TASK_ID" \
  --jobs "$SLURM_CPUS_PER_TASK" --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT"
