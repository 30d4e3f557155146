"""Cutting force against fibre angle at rake 5 deg, run as a sweep (in parallel, resumable: run it
again and finished cases are kept), read back with `efgcut.load_sweep` and plotted next to the
forces Kahwash, Shyha and Maheri state in the text of their paper.

    python examples/fibre_angle_sweep.py   # 4,000 nodes per case (times: docs/benchmarks.md)
    EFGCUT_EXAMPLE_NODES=1200 python examples/fibre_angle_sweep.py
"""

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import efgcut  # noqa: E402
from efgcut.studies import Sweep, run_sweep  # noqa: E402
from efgcut.studies.report import paper_reference  # noqa: E402


def main() -> None:
    nodes = int(os.environ.get("EFGCUT_EXAMPLE_NODES", "4000"))
    rake = 5.0
    # theta 0 is left out: its shear failure spreads through hundreds of re-equilibrations (docs/benchmarks.md).
    thetas = [15.0, 30.0, 45.0, 60.0, 75.0, 90.0]
    sweep = Sweep(base={"rake_deg": rake, "nodes": nodes}, axes={"fibre_angle_deg": thetas})
    folder = f"sweeps/example-fibre-angle-{nodes}"
    run_sweep(folder, sweep, jobs=2)

    results = efgcut.load_sweep(folder)
    done = results[results["status"] == "done"]
    print(
        done[["fibre_angle_deg", "peak_cutting_force", "peak_thrust_force", "cutting_force", "wall_time_s"]].to_string(
            index=False
        )
    )

    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(done["fibre_angle_deg"], done["peak_cutting_force"], "-o", label="efgcut peak $F_c$")
    ax.plot(done["fibre_angle_deg"], done["peak_thrust_force"], "-s", label="efgcut peak $F_t$")
    stated = sorted((theta, fc) for (r, theta), fc in paper_reference().items() if r == rake)
    ax.plot(*zip(*stated), "k*", ms=11, label="paper's EFG $F_c$ (stated in its text)")
    ax.set_xlabel("fibre angle θ (deg)")
    ax.set_ylabel("force (N/mm)")
    ax.set_title(f"rake {rake:g}°, {nodes} nodes")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.savefig(f"{folder}/forces_vs_fibre_angle.png", dpi=120, bbox_inches="tight")
    print(f"wrote {folder}/forces_vs_fibre_angle.png")


# The sweep's workers are started with "spawn": each imports this file, which must not start a
# sweep of its own.
if __name__ == "__main__":
    main()
