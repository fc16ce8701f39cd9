#!/usr/bin/env bash
# The inputs of the README's estimate of a 1000-run campaign on 64 nodes, measured on this
# machine, then the estimate itself (experiments/mpi_campaign.py):
#   - one run's footprint: cartpole-safe and half-cheetah-safe ppo-lag (files, bytes, epochs,
#     wall time, steps/s) with periodic checkpoints every 1e5 steps;
#   - a sweep's own cost per run: 1000 tiny chain-cmdp runs through the local runner (process
#     start, status.json, the table), the rerun that skips all 1000 (reading every status and
#     summary: the start and the end of a campaign), and the same 1000 under mpirun with 2
#     workers (rank 0's busy time per message);
#   - the binary's size (what each node loads when the runs start).
# Writes paper/mpi_campaign_inputs.json and paper/mpi_campaign.md, copied into the README.
#   bash experiments/mpi_campaign.sh            measure (about 1.5 minutes), then estimate
#   bash experiments/mpi_campaign.sh --tables   the estimate from the stored inputs only
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" != --tables ]; then
  tailsafe=${TAILSAFE:-$(bash scripts/release_build.sh)}
  work=runs/mpi_campaign
  rm -rf "$work"
  mkdir -p "$work"
  echo "mpi_campaign: footprint runs" >&2
  "$tailsafe" train --env cartpole-safe --algo ppo-lag --steps 1000000 --seed 1 --quiet \
    --set train.checkpoint_every=100000 train.threads=1 --run-dir "$work/footprint_cartpole" >/dev/null
  "$tailsafe" train --env half-cheetah-safe --algo ppo-lag --steps 200000 --seed 1 --quiet \
    --set train.checkpoint_every=100000 train.threads=1 --run-dir "$work/footprint_cheetah" >/dev/null
  seeds=$(seq -s, 1 1000)
  cat > "$work/tiny.ini" <<INI
[sweep]
name = tiny1000
seeds = $seeds
steps = 512
[grid]
algo.clip = 0.2
[set]
env = chain-cmdp
algo = ppo-lag
train.num_envs = 2
train.threads = 1
algo.steps_per_env = 256
eval.episodes = 3
INI
  now() { date +%s.%N; }
  echo "mpi_campaign: 1000 tiny runs, local runner, 2 at a time" >&2
  t0=$(now)
  "$tailsafe" sweep "$work/tiny.ini" --out "$work/local" --jobs 2 >/dev/null 2>"$work/local.log"
  t1=$(now)
  "$tailsafe" sweep "$work/tiny.ini" --out "$work/local" --jobs 2 >/dev/null 2>"$work/skip.log"
  t2=$(now)
  echo "mpi_campaign: the same under mpirun -n 3" >&2
  mpirun --oversubscribe --allow-run-as-root -n 3 "$tailsafe" sweep "$work/tiny.ini" --mpi \
    --out "$work/mpi" >/dev/null 2>"$work/mpi.log"
  t3=$(now)
  python3 - "$work" "$t0" "$t1" "$t2" "$t3" "$tailsafe" > paper/mpi_campaign_inputs.json <<'PY'
import json, os, re, sys
work, t0, t1, t2, t3, exe = sys.argv[1], *map(float, sys.argv[2:6]), sys.argv[6]

def footprint(d):
    s = json.load(open(os.path.join(d, "summary.json")))
    files = [os.path.join(d, f) for f in os.listdir(d)]
    return {"steps": s["steps"], "epochs": s["epochs"], "wall_s": s["wall_s"],
            "steps_per_s": s["steps_per_s"], "files": len(files),
            "bytes": sum(os.path.getsize(f) for f in files),
            "checkpoint_bytes": os.path.getsize(os.path.join(d, "checkpoint.bin"))}

busy = re.search(r"rank 0 busy ([0-9.]+) s \(CPU ([0-9.]+) s\) for (\d+) messages \(([0-9.]+) ms, "
                 r"CPU ([0-9.]+) ms each\)", open(os.path.join(work, "mpi.log")).read())
print(json.dumps({
    "machine_cores": os.cpu_count(),
    "footprint_cartpole_1e6": footprint(os.path.join(work, "footprint_cartpole")),
    "footprint_cheetah_2e5": footprint(os.path.join(work, "footprint_cheetah")),
    "tiny_runs": 1000,
    "local_sweep_s": round(t1 - t0, 3),
    "skip_all_s": round(t2 - t1, 3),
    "mpi_sweep_s": round(t3 - t2, 3),
    "rank0_busy_s": float(busy.group(1)), "rank0_cpu_s": float(busy.group(2)),
    "rank0_messages": int(busy.group(3)), "rank0_ms_per_message": float(busy.group(4)),
    "rank0_cpu_ms_per_message": float(busy.group(5)),
    "binary_bytes": os.path.getsize(exe),
}, indent=2))
PY
fi
python3 experiments/mpi_campaign.py paper/mpi_campaign_inputs.json > paper/mpi_campaign.md
bash scripts/readme_block.sh mpi_campaign paper/mpi_campaign.md
cat paper/mpi_campaign.md
