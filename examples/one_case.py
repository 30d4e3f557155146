"""One cut: rake 5 deg, fibres at 45 deg. Prints the forces, the force history, and writes the
files `efgcut run` writes (summary.json, history.csv, ParaView snapshots, figures).

    python examples/one_case.py            # the default cloud, 9,288 nodes (times: docs/benchmarks.md)
    EFGCUT_EXAMPLE_NODES=2000 python examples/one_case.py
"""

import os

import efgcut

nodes = int(os.environ.get("EFGCUT_EXAMPLE_NODES", "9288"))
case = efgcut.CuttingCase(rake_deg=5, fibre_angle_deg=45, nodes=nodes)
result = efgcut.simulate(case)

print(
    f"{result.model.region.n_nodes} nodes, chip complete: {result.chip_complete} "
    f"at a tool advance of {result.advance_at_chip} mm"
)
print(f"at chip: Fc {result.cutting_force:.2f} N/mm, Ft {result.thrust_force:.2f} N/mm")
print(f"peak:    Fc {result.peak_cutting_force:.2f} N/mm, Ft {result.peak_thrust_force:.2f} N/mm")
print(result.history[["advance_mm", "newton_iterations", "Fc_N_per_mm", "Ft_N_per_mm"]].to_string(index=False))

folder = result.save(f"runs/example-rake5-theta45-{nodes}")
print(f"wrote {folder}/ (open results.pvd in ParaView)")
