"""Scoring throughput through the Python module against `prix eval --bench` (docs/benchmarks.md).

    PYTHONPATH=build/python python3 python/bench/score.py --data DIR --split test [--metric pdms] [--scenes 100]

Perturbs each scene's expert trajectory as `prix eval --bench` does ((k % 21 - 10) * 0.02: x
scaled, y offset growing with time) and times, on 1 thread:
  * score_many of R perturbed trajectories of one scene (its scorer built before the clock starts),
  * score_many of R trajectories on each of the scenes (one call, scenes x R trajectories),
  * a loop of single score() calls (per-call overhead = its time per trajectory - score_many's),
and runs `prix eval --bench R --threads 1` on the same scenes for the C++ figure.
"""
import argparse
import json
import os
import subprocess
import tempfile
import time

import numpy as np

import prix


def perturbed(traj, repeats):
    out = np.repeat(traj[None], repeats, axis=0).copy()
    for k in range(repeats):
        f = (k % 21 - 10) * 0.02
        out[k, :, 0] *= 1.0 + 0.3 * f
        out[k, :, 1] += f * (np.arange(8) + 1) * 0.25
    return out


def one_round(a, src, scenes):
    sc = prix.Scorer(a.metric, threads=1)
    res = {"scenes": len(scenes), "metric": a.metric}

    # C++: prix eval --bench over the split (the same scenes when --scenes covers the split).
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([a.prix, "eval", "--data", a.data, "--split", a.split, "--agent", "expert", "--metric", a.metric,
                        "--bench", str(a.repeats), "--threads", "1", "--out", tmp, "--no-progress", "--no-report", "--worst",
                        "0", "--allow-invalid"], check=True, stdout=subprocess.DEVNULL)
        timing = json.load(open(os.path.join(tmp, "summary.json")))["timing"]
    res["cli_bench_trajectories_per_s_per_core"] = timing["bench_trajectories_per_s_per_core"]
    res["cli_scenes"] = len(src.tokens(a.split))

    # One scene, many trajectories (scorer built first: setup is not in the figure, as in --bench).
    s = scenes[0]
    trajs = perturbed(s.future_trajectory(), a.one_scene_repeats)
    t0 = time.perf_counter()
    sc.score(s, trajs[0])
    res["scene_setup_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sc.score_many(s, trajs)
    dt = time.perf_counter() - t0
    res["one_scene_trajectories_per_s"] = len(trajs) / dt

    # Across scenes: R perturbed trajectories of every scene in one call (scorers built first).
    sc.score_many(scenes, [x.future_trajectory() for x in scenes])
    all_scenes, all_trajs = [], []
    for x in scenes:
        p = perturbed(x.future_trajectory(), a.repeats)
        all_scenes += [x] * len(p)
        all_trajs.append(p)
    all_trajs = np.concatenate(all_trajs)
    t0 = time.perf_counter()
    sc.score_many(all_scenes, all_trajs)
    dt = time.perf_counter() - t0
    res["across_scenes_trajectories_per_s"] = len(all_trajs) / dt
    sc2 = prix.Scorer(a.metric, threads=2)
    t0 = time.perf_counter()
    sc2.score_many(all_scenes, all_trajs)
    res["across_scenes_trajectories_per_s_2_threads"] = len(all_trajs) / (time.perf_counter() - t0)

    # Single calls: per-call overhead over score_many's per-trajectory time, on the same scene and
    # trajectories; best of 5 alternating rounds (the box is shared).
    n = min(500, len(trajs))
    singles, batches = [], []
    for _ in range(5):
        t0 = time.perf_counter()
        for i in range(n):
            sc.score(s, trajs[i])
        singles.append((time.perf_counter() - t0) / n)
        t0 = time.perf_counter()
        sc.score_many(s, trajs[:n])
        batches.append((time.perf_counter() - t0) / n)
    res["score_call_us"] = min(singles) * 1e6
    res["score_many_per_trajectory_us"] = min(batches) * 1e6
    res["score_call_overhead_us"] = (min(singles) - min(batches)) * 1e6
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="test")
    ap.add_argument("--metric", default="pdms")
    ap.add_argument("--scenes", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--one-scene-repeats", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=3, help="alternating C++ / Python rounds; medians reported")
    ap.add_argument("--prix", default=os.path.join(os.path.dirname(__file__), "..", "..", "build", "prix"))
    a = ap.parse_args()
    src = prix.Source(a.data)
    scenes = [src.scene(t, images=False) for t in src.tokens(a.split)[: a.scenes]]
    rounds = []
    for _ in range(a.rounds):
        scenes = [src.scene(x.token, images=False) for x in scenes]  # fresh scorer caches each round
        rounds.append(one_round(a, src, scenes))
    out = {k: (sorted(r[k] for r in rounds)[len(rounds) // 2] if isinstance(rounds[0][k], float) else rounds[0][k])
           for k in rounds[0]}
    out["rounds"] = a.rounds
    out["across_scenes_vs_cli"] = out["across_scenes_trajectories_per_s"] / out["cli_bench_trajectories_per_s_per_core"]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
