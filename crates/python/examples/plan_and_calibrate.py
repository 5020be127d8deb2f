"""Plan a calibration, run it on exported telemetry, and plot the residuals.

The notebook workflow in one script (each block is a notebook cell):

1. plan: run a campaign (a bundled preset or a scenario file) and read what the estimators
   would recover from it;
2. export the campaign's frames as telemetry (what the flight data would look like);
3. calibrate the full chain model on that telemetry (a pandas DataFrame when pandas is
   installed, else the CSV file), compare with the injected truth, write calibration.json;
4. plot the residuals against the gimbal angles with matplotlib.

    python crates/python/examples/plan_and_calibrate.py --scenario beyond --frames 2000 --out out/

Without matplotlib (or with --no-plot) the plot is skipped.
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

import boresight


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="beyond", help="a preset name or a scenario file")
    p.add_argument("--frames", type=int, default=2000)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--out", default="boresight-out/python-example")
    p.add_argument("--no-plot", action="store_true")
    args = p.parse_args(argv)
    out = pathlib.Path(args.out)

    # --- 1. Plan: what would a campaign of this many frames recover? ---
    export = out / "telemetry"
    plan = boresight.run_campaign(
        args.scenario, out=out / "campaign", frames=args.frames, seed=args.seed, export_telemetry=export
    )
    summary = plan.summary
    print(f"campaign {summary['name']}: {args.frames} frames")
    frames = plan.frames
    status = list(frames["status"])
    print(f"  camera solved on {status.count('solved')} of {len(status)} frames")

    # --- 2 and 3. Calibrate on the exported telemetry ---
    system = export / "system.ron"
    telemetry = export / "telemetry.csv"
    try:
        import pandas as pd

        data = pd.read_csv(telemetry, comment="#")  # what a notebook would have in hand
    except ImportError:
        data = str(telemetry)
    cal = boresight.Calibration.fit(system, data, model="full")
    print(cal)
    truth = json.loads((export / "truth.json").read_text())["folded_chain"]
    injected = [*truth["base_arcsec"], truth["nonorthogonality_arcsec"], *truth["mounting_arcsec"]]
    print(f"{'parameter':<18}{'estimate':>12}{'sigma':>10}{'injected':>12}{'z':>8}")
    z = {}
    for (name, value), true in zip(cal.parameters.items(), injected):
        sigma = cal.sigmas[name]
        z[name] = (value - true) / sigma
        print(f"{name:<18}{value:12.3f}{sigma:10.3f}{true:12.3f}{z[name]:8.2f}")
    (out / "calibration.json").write_text(cal.to_json())

    # Predict the camera at the telemetry's poses (the boresight direction for pointing).
    lines = [l for l in telemetry.read_text().splitlines() if not l.startswith("#")]
    t = np.genfromtxt(lines, delimiter=",", names=True)
    tracker = np.stack([t[f"tracker_q{c}"] for c in "wxyz"], axis=1)
    encoders = np.stack([t["outer_deg"], t["inner_deg"]], axis=1)
    predicted = cal.predict(tracker, encoders, t["time_s"])
    print(f"median predicted boresight sigma {np.median(predicted['boresight_sigma_arcsec']):.3f} arcsec")

    # --- 4. Residuals against the gimbal angles ---
    r = cal.residuals
    r = r if isinstance(r, dict) else {
        "outer_deg": r["outer_deg"].to_numpy(),
        "inner_deg": r["inner_deg"].to_numpy(),
        "residual_arcsec": r[["residual_x_arcsec", "residual_y_arcsec", "residual_roll_arcsec"]].to_numpy(),
    }
    plotted = None
    if not args.no_plot:
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            print("matplotlib is not installed: no plot")
        else:
            fig, axes = plt.subplots(1, 3, figsize=(13, 4))
            for ax, key in zip(axes[:2], ("outer_deg", "inner_deg")):
                for k, label in enumerate(("x", "y", "roll")):
                    ax.plot(r[key], r["residual_arcsec"][:, k], ".", ms=3, label=label)
                ax.set_xlabel(key.replace("_deg", " angle (deg)"))
                ax.set_ylabel("residual (arcsec)")
                ax.legend()
            bore = np.hypot(r["residual_arcsec"][:, 0], r["residual_arcsec"][:, 1])
            axes[2].hist(bore, bins=40)
            axes[2].set_xlabel("boresight residual (arcsec)")
            fig.suptitle(f"{summary['name']}: full model residuals")
            fig.tight_layout()
            plotted = out / "residuals.png"
            fig.savefig(plotted, dpi=80)
            print(f"wrote {plotted}")
    return {"calibration": cal, "z": z, "plot": plotted, "residuals": r}


if __name__ == "__main__":
    main()
