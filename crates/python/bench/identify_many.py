"""Benchmark: Solver.identify_many against the Rust identification on the same frames.

    python crates/python/bench/identify_many.py [--frames 10000] [--bin target/release/boresight]

Simulates the frames (the tests' NumPy simulator: random attitudes, a 10 deg 1024 x 1024
pinhole, stars to V 6.0, 0.1 px noise, fluxes), writes them as FRAMES.json and runs
`boresight identify` on them (one thread; it times each frame's `Solver::identify` alone),
and `identify_many` on one and on two threads and a Python loop of `identify`, in `--repeat`
rounds of all four (the fastest of each kept), and prints
the time per frame of each and the ratios the issue's targets are about. Statuses are checked
to agree frame by frame.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import boresight  # noqa: E402
from conftest import fields  # noqa: E402

FOV, W, H = 10.0, 1024, 1024


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--frames", type=int, default=10000)
    p.add_argument("--bin", default=str(HERE.parents[2] / "target" / "release" / "boresight"))
    p.add_argument("--repeat", type=int, default=3, help="rounds of every variant (the fastest of each kept)")
    args = p.parse_args()

    t0 = time.perf_counter()
    sim = fields(args.frames, fov_deg=FOV, width=W, height=H, mag_limit=6.0, sigma_px=0.1, seed=2026, min_stars=3)
    frames = [f.centroids for f in sim]
    fluxes = [f.flux for f in sim]
    print(f"{args.frames} frames simulated in {time.perf_counter() - t0:.1f} s; "
          f"{np.mean([len(f) for f in frames]):.1f} centroids per frame on average")

    solver = boresight.Solver(FOV, W, H, mag_limit=6.5, sigma_px=0.1, epoch_year=2025.0)
    variants = {
        "threads=1": lambda: solver.identify_many(frames, fluxes=fluxes, threads=1),
        "threads=2": lambda: solver.identify_many(frames, fluxes=fluxes, threads=2),
        "loop": lambda: [solver.identify(c, flux=fl) for c, fl in zip(frames, fluxes)],
    }
    best = {name: float("inf") for name in variants}
    results = {}
    rust_us = None
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "frames.json"
        path.write_text(json.dumps({
            "fov_deg": FOV, "width_px": W, "height_px": H, "epoch_year": 2025.0,
            "frames": [{"id": i, "centroids": c.tolist(), "flux": fl.tolist()} for i, (c, fl) in enumerate(zip(frames, fluxes))],
        }))
        out = pathlib.Path(tmp) / "results.jsonl"
        # Rounds of every variant in turn, the Rust one included, the fastest of each kept: a
        # slow spell on a shared machine then costs one round of each rather than one variant.
        for _ in range(args.repeat):
            subprocess.run([args.bin, "identify", "--frames", str(path), "--out", str(out), "--force"], check=True, capture_output=True)
            lines = [json.loads(l) for l in out.read_text().splitlines()]
            run_us = np.array([l["time_us"] for l in lines])
            if rust_us is None or run_us.sum() < rust_us.sum():
                rust_us = run_us
            for name, fn in variants.items():
                t = time.perf_counter()
                result = fn()
                elapsed = time.perf_counter() - t
                if elapsed < best[name]:
                    best[name], results[name] = elapsed, result
    rust_status = [l["status"] for l in lines]
    one_s, two_s, loop_s = best["threads=1"], best["threads=2"], best["loop"]
    one, two, loop = results["threads=1"], results["threads=2"], results["loop"]
    for name, results in (("threads=1", one), ("threads=2", two), ("identify loop", loop)):
        statuses = [r.status for r in results]
        if statuses != rust_status:
            raise SystemExit(f"{name}: statuses differ from boresight identify's")
    n = args.frames
    rust = rust_us.sum() / n
    print(f"solved {rust_status.count('solved')} of {n} frames (same status as the CLI on every frame)")
    print(f"Rust Solver::identify (boresight identify, 1 thread): {rust:8.1f} us/frame (sum of per-frame times)")
    print(f"identify_many, threads=1:                            {one_s / n * 1e6:8.1f} us/frame  ({one_s / n * 1e6 / rust:.2f}x Rust)")
    print(f"identify_many, threads=2:                            {two_s / n * 1e6:8.1f} us/frame  ({two_s / n * 1e6 / rust:.2f}x Rust, {one_s / two_s:.2f}x faster than 1 thread)")
    print(f"Python loop of identify():                           {loop_s / n * 1e6:8.1f} us/frame  ({loop_s / n * 1e6 / rust:.2f}x Rust)")
    # The identification's own time inside the bindings (each result's `time_us`, in the
    # fastest round): where the one-thread gap lies, in the bindings or in `Solver::identify` itself.
    inner = sum(r.time_us for r in one) / n
    print(f"  of which Solver::identify inside the bindings:     {inner:8.1f} us/frame  ({inner / rust:.2f}x Rust)")


if __name__ == "__main__":
    main()
