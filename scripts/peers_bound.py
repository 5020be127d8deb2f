#!/usr/bin/env python3
"""The best any solver can do on the issue 18 bench's frames: the Cramer-Rao bound.

    peers_bound.py BENCH_DIR OUT_DIR SCENARIO...

For each SCENARIO, OUT_DIR/SCENARIO.frames.json (written by scripts/peers.sh) holds each
frame's true stars (the centroids whose truth `hip` is not -1) and the centroid noise put in
(`noise_px`, per axis). From the true stars alone, with every star identified and the noise
known, an unbiased attitude estimate has at least the covariance sigma^2 (sum J_i^T J_i)^-1,
J_i = [[1, 0, -y_i], [0, 1, x_i]] for star i at (x_i, y_i) on the focal plane (radians: pixels
over the focal length; the tangent-plane terms of a 30 degree field change it by under 2 %).
The bench calls a solution correct when its boresight is within 36 arcsec and its rotation
within 0.1 degree (BENCH_DIR/peer_solve.py, imported: one definition). For an efficient
estimator, each frame is then correct with the probability that a normal error of that
covariance falls within both (Monte Carlo, 4,000 draws a frame, seeded).

Printed, per scenario, for a solver that answers "solved" exactly when the bound's roll sigma
is at most T (the only freedom a solver has that keeps its errors honest): the share of frames
with 3 or more (4 or more) real stars solved, the expected share solved and correct, and the
expected number of false solutions (solved, not correct). A solver that claims more frames
correct than the bound allows, with no more false ones, has a covariance that lies. With
OUT_DIR/SCENARIO.ours.jsonl present, our own line is added: its solved share, correct share and
false count, scored as scripts/peers_score.py does.

Not part of CI or the tests (it needs numpy and the bench folder).
"""
import json
import sys
from pathlib import Path

import numpy as np

BENCH = Path(sys.argv[1])
OUT = Path(sys.argv[2])
sys.path.insert(0, str(BENCH))
from eval_project import q_to_R  # noqa: E402
from peer_solve import (BORESIGHT_TOL_ARCSEC, ROT_TOL_ARCSEC, angle_arcsec,  # noqa: E402
                        orthonormalize, rot_err_arcsec)

ARCSEC = np.pi / (180 * 3600)
THRESHOLDS = [60, 90, 120, 150, 180, 250, 400, float("inf")]
DRAWS = 4000


def bound(frames, noise_px, focal_px, rng):
    """(real stars, roll sigma arcsec, probability correct) of every frame of 3+ real stars."""
    out = []
    for fr in frames:
        hips = fr["truth"]["hip"]
        xy = np.array([c for c, h in zip(fr["centroids"], hips) if h >= 0], dtype=float)
        n = len(xy)
        if n < 3:
            continue
        # Focal-plane radians about the principal point; which centre is used does not matter
        # for the roll, and the bench's image centre is the principal point.
        p = (xy - np.array([fr.get("width_px", 1024) / 2, fr.get("height_px", 1024) / 2])) / focal_px
        fisher = np.zeros((3, 3))
        for x, y in p:
            j = np.array([[1.0, 0.0, -y], [0.0, 1.0, x]])
            fisher += j.T @ j
        cov = np.linalg.inv(fisher) * (noise_px / focal_px) ** 2
        e = rng.multivariate_normal(np.zeros(3), cov, size=DRAWS)
        boresight = np.hypot(e[:, 0], e[:, 1]) / ARCSEC
        rotation = np.linalg.norm(e, axis=1) / ARCSEC
        ok = (boresight < BORESIGHT_TOL_ARCSEC) & (rotation < ROT_TOL_ARCSEC)
        out.append((n, np.sqrt(cov[2, 2]) / ARCSEC, ok.mean()))
    return out


def ours(scenario, frames):
    """(real stars, solved, correct) of our lines, frames of 3+ real stars."""
    path = OUT / f"{scenario}.ours.jsonl"
    if not path.exists():
        return None
    lines = {}
    for raw in path.open():
        line = json.loads(raw)
        lines[line["id"]] = line
    rows = []
    for fr in frames:
        n = sum(h >= 0 for h in fr["truth"]["hip"])
        if n < 3:
            continue
        line = lines.get(fr["id"], {})
        solved = line.get("status") == "solved"
        correct = False
        if solved:
            # As scripts/peers_score.py scores our lines.
            R = orthonormalize(q_to_R(line["camera_q"]))
            Rt = np.array(fr["truth"]["R_icrs_to_cam"])
            eb, er = angle_arcsec(R[2], Rt[2]), rot_err_arcsec(R, Rt)
            correct = eb < BORESIGHT_TOL_ARCSEC and er < ROT_TOL_ARCSEC
        rows.append((n, solved, correct))
    return rows


def main():
    rng = np.random.default_rng(20261225)
    for scenario in sys.argv[3:]:
        data = json.loads((OUT / f"{scenario}.frames.json").read_text())
        for fr in data["frames"]:
            fr.setdefault("width_px", data["width_px"])
            fr.setdefault("height_px", data["height_px"])
        rows = bound(data["frames"], data["noise_px"], data["focal_px"], rng)
        print(f"\n### {scenario}: {data['fov_deg']} deg field, {data['noise_px']} px noise, "
              f"false detections {data['false_stars']} a frame\n")
        print("| solved when the bound's roll sigma is at most | >= 3 stars: solved | expected correct "
              "| >= 4 stars: solved | expected correct | expected false (>= 3) |")
        print("|---|---|---|---|---|---|")
        for t in THRESHOLDS:
            cells = []
            for least in (3, 4):
                sub = [r for r in rows if r[0] >= least]
                acc = [r for r in sub if r[1] <= t]
                cells.append(f"{100 * len(acc) / len(sub):.2f} %")
                cells.append(f"{100 * sum(r[2] for r in acc) / len(sub):.2f} %")
            false = sum(1 - r[2] for r in rows if r[1] <= t)
            label = "any (every frame solved)" if t == float("inf") else f"{t:.0f} arcsec"
            print(f"| {label} | {' | '.join(cells)} | {false:.2f} |")
        mine = ours(scenario, data["frames"])
        if mine is not None:
            cells = []
            for least in (3, 4):
                sub = [r for r in mine if r[0] >= least]
                cells.append(f"{100 * sum(r[1] for r in sub) / len(sub):.2f} %")
                cells.append(f"{100 * sum(r[2] for r in sub) / len(sub):.2f} % (measured)")
            false = sum(r[1] and not r[2] for r in mine)
            print(f"| boresight (roll sigma at most 120 arcsec, its own covariance) | "
                  f"{' | '.join(cells)} | {false} (measured) |")


if __name__ == "__main__":
    main()
