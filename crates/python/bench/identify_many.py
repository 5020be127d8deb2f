"""Benchmark: Solver.identify_many against the Rust identification on the same frames.

    python crates/python/bench/identify_many.py [--frames 10000] [--bin target/release/boresight]

Simulates the frames (the tests' NumPy simulator: random attitudes, a 10 deg 1024 x 1024
pinhole, stars to V 6.0, 0.1 px noise, fluxes), writes them as FRAMES.json and runs
`boresight identify` on them (one thread; it times each frame's `Solver::identify` alone, and
prints the whole per-frame work: checks, unprojection, identification, result line),
and `identify_many` on one and on two threads and a Python loop of `identify`, in `--repeat`
paired rounds (the command line, then the three variants right after it), and prints the time
per frame of each and the ratios the issue's targets are about, each taken within a round and
summarised by the median over the rounds. Statuses are checked to agree frame by frame.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import re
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
    p.add_argument("--repeat", type=int, default=9, help="paired rounds: the command line, then every variant")
    args = p.parse_args()

    t0 = time.perf_counter()
    sim = fields(args.frames, fov_deg=FOV, width=W, height=H, mag_limit=6.0, sigma_px=0.1, seed=2026, min_stars=3)
    frames = [f.centroids for f in sim]
    fluxes = [f.flux for f in sim]
    print(f"{args.frames} frames simulated in {time.perf_counter() - t0:.1f} s; "
          f"{np.mean([len(f) for f in frames]):.1f} centroids per frame on average")

    solver = boresight.Solver(FOV, W, H, mag_limit=6.5, sigma_px=0.1, epoch_year=2025.0)
    # Frame by frame on every side (no pooled second pass), as the loop of `identify` is and as
    # docs/performance.md measured it.
    variants = {
        "threads=1": lambda: solver.identify_many(frames, fluxes=fluxes, threads=1, pool_noise=False),
        "threads=2": lambda: solver.identify_many(frames, fluxes=fluxes, threads=2, pool_noise=False),
        "loop": lambda: [solver.identify(c, flux=fl) for c, fl in zip(frames, fluxes)],
    }
    rounds = []  # per round: the CLI's us/frame, each variant's wall us/frame, the inner sum
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "frames.json"
        path.write_text(json.dumps({
            "fov_deg": FOV, "width_px": W, "height_px": H, "epoch_year": 2025.0,
            "frames": [{"id": i, "centroids": c.tolist(), "flux": fl.tolist()} for i, (c, fl) in enumerate(zip(frames, fluxes))],
        }))
        out = pathlib.Path(tmp) / "results.jsonl"
        # Paired rounds: the command line, then every variant at once after it. This VM's speed
        # drifts by up to 40 % over tens of seconds, so a ratio is taken within a round (its
        # two sides a second apart) and the rounds' ratios are summarised by their median.
        for _ in range(args.repeat):
            cli = subprocess.run([args.bin, "identify", "--frames", str(path), "--out", str(out), "--force", "--no-pool-noise"], check=True, capture_output=True, text=True)
            lines = [json.loads(l) for l in out.read_text().splitlines()]
            # Its summary line: the whole per-frame work (checks, unprojection, identification,
            # result line), the same work as identify_many's, without the file's parsing.
            whole = re.search(r": ([0-9.]+) us a frame, of which", cli.stderr)
            if whole is None:
                raise SystemExit(f"no per-frame time in boresight identify's summary: {cli.stderr!r}")
            row = {"rust": float(np.mean([l["time_us"] for l in lines])), "rust_whole": float(whole.group(1))}
            for name, fn in variants.items():
                t = time.perf_counter()
                result = fn()
                row[name] = (time.perf_counter() - t) / len(frames) * 1e6
                if [r.status for r in result] != [l["status"] for l in lines]:
                    raise SystemExit(f"{name}: statuses differ from boresight identify's")
                if name == "threads=1":
                    # The identification's own time inside the bindings (each result's
                    # `time_us`): the same call's Rust part, measured at the same moment.
                    row["inner"] = sum(r.time_us for r in result) / len(frames)
            rounds.append(row)
    statuses = [l["status"] for l in lines]
    n = args.frames

    def col(key):
        return np.array([r[key] for r in rounds])

    def spread(v):
        return f"median {np.median(v):.2f}, range {v.min():.2f}-{v.max():.2f}"

    rust, one, two, loop, inner = col("rust"), col("threads=1"), col("threads=2"), col("loop"), col("inner")
    whole = col("rust_whole")
    print(f"solved {statuses.count('solved')} of {n} frames (same status as the CLI on every frame, every round)")
    print(f"{len(rounds)} paired rounds, us/frame as median (min-max):")
    for label, v in (("Rust Solver::identify (boresight identify, 1 thread)", rust),
                     ("Rust per-frame work (boresight identify, 1 thread)", whole),
                     ("identify_many, threads=1", one), ("identify_many, threads=2", two),
                     ("Python loop of identify()", loop),
                     ("  Solver::identify inside identify_many, threads=1", inner)):
        print(f"  {label:54s} {np.median(v):6.2f} ({v.min():.2f}-{v.max():.2f})")
    print("ratios within each round:")
    print(f"  identify_many threads=1 / Rust Solver::identify:     {spread(one / rust)}")
    print(f"  identify_many threads=1 / Rust per-frame work:       {spread(one / whole)}")
    print(f"  identify_many threads=1 / its own Solver::identify:  {spread(one / inner)}")
    print(f"  Solver::identify in the bindings / in the CLI:       {spread(inner / rust)}")
    print(f"  threads=1 / threads=2 (faster with two):             {spread(one / two)}")
    print(f"  Python loop / Rust:                                  {spread(loop / rust)}")


if __name__ == "__main__":
    main()
