#!/usr/bin/env python3
"""Score scripts/peers.sh's output: per scenario, both solvers' table, issue 18's targets and
every miss of ours, as Markdown on standard output.

Usage: peers_score.py BENCH_DIR OUT_DIR SCENARIO...

Correctness is the bench's own rule (peer_solve.py: boresight within 36 arcsec and rotation
within 0.1 degree), imported from BENCH_DIR so that there is one definition. A solution is
false when its status is solved (ours: "solved"; `undetermined` is not) and it is not correct.
Frames are counted by the number of REAL (catalogue) stars they show: truth.hip >= 0.
"""
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, sys.argv[1])
from eval_project import q_to_R  # noqa: E402
from peer_solve import (BORESIGHT_TOL_ARCSEC, ROT_TOL_ARCSEC, angle_arcsec,  # noqa: E402
                        orthonormalize, rot_err_arcsec)

OUT = Path(sys.argv[2])
SCENARIOS = sys.argv[3:]
MAX_LISTED = 40


def read_lines(path):
    return {str(r["id"]): r for r in map(json.loads, filter(str.strip, open(path)))}


def score_ours(frame, r):
    """(solved, correct, within tolerance, err_boresight_arcsec, err_rot_arcsec, time_us) of our line. As in
    eval_project.py, only a `solved` line can be correct; an `undetermined` one keeps its errors
    for the list of misses."""
    if r.get("camera_q") is None:
        return False, False, False, None, None, r.get("time_us", 0.0)
    R, Rt = orthonormalize(q_to_R(r["camera_q"])), np.array(frame["truth"]["R_icrs_to_cam"])
    eb, er = angle_arcsec(R[2], Rt[2]), rot_err_arcsec(R, Rt)
    within = eb < BORESIGHT_TOL_ARCSEC and er < ROT_TOL_ARCSEC
    solved = r["status"] == "solved"
    return solved, solved and within, within, eb, er, r["time_us"]


def rows_of(scenario):
    F = json.load(open(OUT / f"{scenario}.frames.json"))
    ours, peer = read_lines(OUT / f"{scenario}.ours.jsonl"), read_lines(OUT / f"{scenario}.tetra3rs.jsonl")
    rows = {"boresight": [], "tetra3rs": []}
    for fr in F["frames"]:
        key, n_real = str(fr["id"]), sum(h >= 0 for h in fr["truth"]["hip"])
        o = ours[key]
        solved, correct, within, eb, er, t = score_ours(fr, o)
        rows["boresight"].append(dict(frame=fr, line=o, n_real=n_real, status=o["status"], solved=solved,
                                      correct=correct, within=within, eb=eb, er=er, t=t))
        p = peer[key]
        rows["tetra3rs"].append(dict(n_real=n_real, status=p["status"], solved=p["solved"],
                                     correct=p["correct"], within=p["correct"], eb=p.get("err_boresight_arcsec"),
                                     er=p.get("err_rot_arcsec"), t=p["t_us"]))
    return F, rows


def frac(rows, pick, key="correct"):
    sel = [r for r in rows if pick(r["n_real"])]
    ok = sum(r[key] for r in sel)
    return (ok / len(sel) if sel else float("nan")), ok, len(sel)


def fmt(f):
    value, ok, n = f
    return f"{100 * value:.2f} % ({ok}/{n})"


def summary(rows):
    t = np.array([r["t"] for r in rows])
    return dict(ge3=frac(rows, lambda n: n >= 3), eq3=frac(rows, lambda n: n == 3),
                ge4=frac(rows, lambda n: n >= 4), ge3_within=frac(rows, lambda n: n >= 3, "within"),
                ge4_within=frac(rows, lambda n: n >= 4, "within"), false=sum(r["solved"] and not r["correct"] for r in rows),
                status=Counter(r["status"] for r in rows), median=float(np.median(t)),
                p90=float(np.percentile(t, 90)))


def targets(scenario, s, peer):
    """(target, measured, met) rows of issue 18 for this scenario."""
    zero_false = ("no false solution", str(s["false"]), s["false"] == 0)
    if scenario.startswith("fov"):
        return [(">= 3 stars: >= 99.9 % correct", fmt(s["ge3"]), s["ge3"][0] >= 0.999), zero_false]
    if scenario == "noise05":
        return [(">= 3 stars: >= 95 % correct", fmt(s["ge3"]), s["ge3"][0] >= 0.95),
                (">= 4 stars: >= 99.5 % correct", fmt(s["ge4"]), s["ge4"][0] >= 0.995), zero_false]
    if scenario == "false2":
        return [zero_false, (">= 4 real stars: >= 99 % correct", fmt(s["ge4"]), s["ge4"][0] >= 0.99)]
    ratio = s["median"] / peer["median"]
    return [(">= 3 stars: >= 99.5 % correct", fmt(s["ge3"]), s["ge3"][0] >= 0.995),
            ("median time <= 0.5 x tetra3rs'", f"{s['median']:.1f} / {peer['median']:.1f} us = {ratio:.3f}",
             ratio <= 0.5), zero_false]


def describe_miss(r):
    """One line on a frame of ours that is a miss: its stars, status, reason, errors."""
    fr, line = r["frame"], r["line"]
    hips = fr["truth"]["hip"]
    right = sum(hips[i] == h for i, h in line.get("matched", []))
    parts = [f"id {fr['id']}", f"{r['n_real']} real + {fr['truth']['n_false']} false", line["status"]]
    if line.get("matched"):
        parts.append(f"matched {len(line['matched'])} ({right} right)")
    if r["eb"] is not None:
        parts.append(f"err boresight {r['eb']:.1f}\" rot {r['er'] / 3600:.3f} deg")
        parts.append(f"sigma boresight {line['boresight_sigma_arcsec']:.1f}\" roll "
                     f"{line['roll_sigma_arcsec']:.1f}\", sigma_px {line['sigma_px_estimated']:.2f}")
    reason = line.get("reason")
    if reason:
        parts.append(reason["message"])
        best = reason.get("best_candidate")
        if best:
            ok = sum(hips[i] == h for i, h in zip(best["centroids"], best["hips"]))
            parts.append(f"best {ok}/3 right, {best['matched']}/{best['predicted']} matched, "
                         f"unseen bright {best['unseen_bright']}/{best['predicted_bright']}, "
                         f"P_false {best['false_match_probability']:.2g}")
    return "; ".join(parts)


def main():
    print("| scenario | solver | frames | >= 3 stars: correct | = 3: correct | >= 4: correct | false | "
          "statuses | median us | p90 us | >= 3 / >= 4 within tolerance, any status |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|")
    details = []
    for sc in SCENARIOS:
        F, rows = rows_of(sc)
        s = {k: summary(v) for k, v in rows.items()}
        for solver, v in s.items():
            st = ", ".join(f"{k} {n}" for k, n in sorted(v["status"].items()))
            print(f"| {sc} | {solver} | {len(rows[solver])} | {fmt(v['ge3'])} | {fmt(v['eq3'])} | "
                  f"{fmt(v['ge4'])} | {v['false']} | {st} | {v['median']:.1f} | {v['p90']:.1f} | "
                  f"{fmt(v['ge3_within'])} / {fmt(v['ge4_within'])} |")
        details.append(f"\n### {sc}: fov {F['fov_deg']} deg, noise {F['noise_px']} px, false "
                       f"{F['false_stars']}, seed {F['seed']}\n\n| target | measured | met |\n|---|---|---|")
        details += [f"| {t} | {m} | {'yes' if ok else 'no'} |" for t, m, ok in
                    targets(sc, s["boresight"], s["tetra3rs"])]
        # False solutions first, then the other frames of 3 or more real stars not solved right.
        misses = sorted((r for r in rows["boresight"] if (r["n_real"] >= 3 and not r["correct"])
                         or (r["solved"] and not r["correct"])), key=lambda r: not r["solved"])
        kinds = Counter((min(r["n_real"], 5), r["status"]) for r in misses)
        details.append(f"\nOur misses: {len(misses)} ("
                       + ", ".join(f"{n} with {k[0]}{'+' if k[0] == 5 else ''} real stars {k[1]}"
                                   for k, n in sorted(kinds.items())) + ")\n")
        und = [r for r in misses if r["status"] == "undetermined"]
        right = sum(all(r["frame"]["truth"]["hip"][i] == h for i, h in r["line"]["matched"]) for r in und)
        details.append(f"Of the {len(und)} undetermined: {right} with every matched star right, "
                       f"{sum(r['within'] for r in und)} within tolerance.\n")
        # Every false solution and miss of 4 or more real stars (up to MAX_LISTED), then a few
        # of the 3-star ones.
        major = [r for r in misses if r["solved"] or r["n_real"] >= 4]
        details += [f"- {describe_miss(r)}" for r in major[:MAX_LISTED]]
        details += [f"- {describe_miss(r)}" for r in [r for r in misses if r not in major][:10]]
    print("\n".join(details))


if __name__ == "__main__":
    main()
