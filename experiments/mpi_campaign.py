"""A 1000-run campaign on 64 nodes, on paper: what `tailsafe sweep --mpi` demands of rank 0 and
of the shared file system, from the per-run figures experiments/mpi_campaign.sh measured on this
machine. Prints the README's Markdown block.

    python3 experiments/mpi_campaign.py paper/mpi_campaign_inputs.json [--cores-per-node 32]

The model: N = nodes x cores ranks, rank 0 coordinating and N - 1 one-run workers; runs take
the measured single-thread wall time (half-cheetah-safe's 2e5-step rate extrapolated to 2e6
steps, as in Table 1); a run's files are those of the measured run directories; rank 0 serves
one message per run (report + next assignment) in its measured busy time. The greedy schedule
(every free worker takes the next run) is simulated event by event."""

import argparse
import heapq
import json


def simulate(runs, workers, duration, service):
    """Makespan and rank 0's worst queueing delay: workers ask at t = 0 (a burst), then one
    report per finished run; rank 0 answers in arrival order, `service` seconds each."""
    free_at = 0.0  # when rank 0 is next idle
    events = [(0.0, w) for w in range(workers)]  # (time a worker asks, worker)
    heapq.heapify(events)
    started = finished = 0
    makespan = worst_wait = 0.0
    while events:
        t, w = heapq.heappop(events)
        begin = max(t, free_at)
        worst_wait = max(worst_wait, begin - t)
        free_at = begin + service
        if t > 0:
            finished += 1
            makespan = max(makespan, t)
        if started < runs:
            started += 1
            heapq.heappush(events, (free_at + duration, w))
    return makespan, worst_wait


def main():
    p = argparse.ArgumentParser()
    p.add_argument("inputs")
    p.add_argument("--nodes", type=int, default=64)
    p.add_argument("--cores-per-node", type=int, default=32)
    p.add_argument("--runs", type=int, default=1000)
    a = p.parse_args()
    m = json.load(open(a.inputs))
    service = m["rank0_ms_per_message"] / 1e3
    cart, cheetah = m["footprint_cartpole_1e6"], m["footprint_cheetah_2e5"]
    # Per-run sweep overhead: the tiny runs' whole cost (process start, a 512-step run, the
    # status file) per run and core.
    overhead = m["local_sweep_s"] * 2 / m["tiny_runs"]
    # (name, footprint, scale to the campaign's steps): time and progress rows grow with the
    # steps, the checkpoint does not.
    tasks = [("cartpole-safe, 1e6 steps", cart, 1.0),
             ("half-cheetah-safe, 2e6 steps", cheetah, 2e6 / cheetah["steps"])]
    workers = {c: a.nodes * c - 1 for c in (2, a.cores_per_node)}
    rows = []
    for name, f, scale in tasks:
        duration = f["wall_s"] * scale + overhead
        steps = f["steps"] * scale
        epochs_per_s = f["epochs"] / f["wall_s"]
        data = f["checkpoint_bytes"] + (f["bytes"] - f["checkpoint_bytes"]) * scale
        # A crash halfway: every run in flight restarts from scratch, or with
        # train.checkpoint_every = 1e5 loses half an interval on average.
        interval_s = 1e5 / f["steps_per_s"]
        for cores, w in workers.items():
            makespan, wait = simulate(a.runs, w, duration, service)
            in_flight = min(w, a.runs)
            busy = a.runs * service / makespan
            # Files: each run creates its directory's files (plus a temporary per atomic write:
            # status.json twice, checkpoint.bin, a state.bin every 1e5 steps).
            creates = f["files"] + 1 + 2 + 1 + steps / 1e5
            lost_without = in_flight * duration / 2 / 3600
            lost_with = in_flight * interval_s / 2 / 3600
            rows.append((name, f"{a.nodes} x {cores}", w, f"{makespan / 3600:.2f} h"
                         if makespan > 3600 else f"{makespan / 60:.1f} min",
                         f"{100 * busy:.3f}%", f"{wait * 1e3:.0f} ms",
                         f"{in_flight * creates / max(1.0, in_flight * service):,.0f}",
                         f"{in_flight * 2 * epochs_per_s:,.0f}",
                         f"{a.runs * data / 1e9:.2f} GB",
                         f"{lost_without:.1f} / {lost_with:.2f} core-h"))
    out = []
    out.append("| runs of | nodes x cores | workers | makespan | rank 0 busy | worst wait for "
               "rank 0 | file creates/s at the start | progress writes/s | data | lost by a crash "
               "halfway, without / with checkpoints |")
    out.append("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        out.append("| " + " | ".join(str(x) for x in r) + " |")
    out.append("")
    out.append(
        f"Measured here ({m['machine_cores']} cores, release build): rank 0 spends "
        f"{m['rank0_ms_per_message']:.3f} ms per message ({m['rank0_messages']} messages for "
        f"{m['tiny_runs']} tiny runs under `mpirun -n 3`); the local runner takes "
        f"{m['local_sweep_s']:.1f} s for those runs two at a time ({1e3 * overhead:.0f} ms of "
        f"process start, training and status per run and core) and {m['skip_all_s']:.2f} s to "
        f"skip all {m['tiny_runs']} on a rerun and rebuild the tables (reading every status.json "
        f"and summary.json); a run directory holds {cart['files']} files, "
        f"{cart['bytes'] / 1e6:.2f} MB for cartpole-safe ({cart['epochs']} epochs, "
        f"{cart['wall_s']:.1f} s on one core) and {cheetah['bytes'] / 1e6:.2f} MB for "
        f"half-cheetah-safe after {cheetah['steps']:,} steps ({cheetah['wall_s']:.1f} s); the "
        f"binary is {m['binary_bytes'] / 1e6:.1f} MB.")
    print("\n".join(out))


if __name__ == "__main__":
    main()
