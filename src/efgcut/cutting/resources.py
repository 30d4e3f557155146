"""Whether a case fits the machine: its memory and time estimated from the settings alone, and
refused before anything is built (a huge cloud otherwise fails minutes later with a MemoryError).

This is the one part of the settings that depends on the host (its memory) and that counts grid
lines, so it is a call of its own, `check_resources(case)`, made once before a build
(`cutting.model.build_model`) and for every case of a sweep when the sweep is defined; a case
itself is valid or not whatever machine reads it. The fitted constants and what they were
fitted to: docs/benchmarks.md, "Settings and resources".
"""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path

from ..errors import ResourceError
from ..solver import resolve_backend
from .config import OPTION_NAMES, CuttingCase, grid
from .config.case import fine_zone_cells

BASE_MB, MB_PER_NODE, MB_PER_POINT = 100.0, 0.0152, 0.0033
SECONDS_AT_DEFAULT, DEFAULT_NODES = 2.4, 9356
# Beyond this many cells in the finest zone the exact grid is not even built to count nodes.
_COUNT_EXACTLY_BELOW = 2e7


@functools.lru_cache(maxsize=1)
def machine_memory_mb() -> float:
    """Memory this process may use: physical memory, or less under a cgroup or ulimit cap."""
    import resource

    limits = [os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")]
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft not in (resource.RLIM_INFINITY, -1) and soft > 0:
        limits.append(soft)
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(path).read_text().strip()
        except OSError:
            continue
        if text.isdigit() and int(text) < 1 << 60:
            limits.append(int(text))
    return min(limits) / 2**20


def theta_cost_factor(theta_deg: float) -> float:
    """Run time relative to theta 30-90 at the same cloud: fibres near the cutting direction fail
    in long shear cascades (the measured factors: docs/benchmarks.md)."""
    theta = abs(float(theta_deg)) % 180.0
    theta = min(theta, 180.0 - theta)
    return 20.0 if theta < 7.5 else 2.0 if theta < 22.5 else 1.0


def expected_chips(case: CuttingCase) -> float:
    """The chips a run is expected to cut, for its time: those asked for, or, cutting to a length,
    one per depth of cut of advance (a chip takes about a depth of cut of the layer); each costs
    about as much as the first (docs/benchmarks.md)."""
    if case.chips is not None:
        return float(case.chips)
    if case.cut_length_mm is not None:
        return max(1.0, math.ceil(case.cut_length_mm / case.depth_mm))
    return 1.0


def estimated_nodes(case: CuttingCase) -> tuple[float, float]:
    """(nodes the cloud will have, most nodes this depth allows). The cloud's finest spacing is
    searched between depth / 200 and depth (cutting/geometry.py), so the depth bounds the count
    from both sides whatever nodes asks for."""
    fewest, most = _node_bounds(tuple((k, getattr(case, k)) for k in grid.GRID_SETTINGS))
    return min(max(float(case.nodes), fewest), most), most


@functools.lru_cache(maxsize=256)
def _node_bounds(settings: tuple) -> tuple[float, float]:
    case = CuttingCase.model_construct(**dict(settings))
    fewest = fine_zone_cells(case, case.depth_mm)
    if fewest > _COUNT_EXACTLY_BELOW:
        return fewest, math.inf
    fewest = float(grid.node_count(*grid.grid_lines(case, case.depth_mm)))
    finest = case.depth_mm / 200.0
    if fine_zone_cells(case, finest) > _COUNT_EXACTLY_BELOW:
        most = fine_zone_cells(case, finest)
    else:
        most = float(grid.node_count(*grid.grid_lines(case, finest)))
    return fewest, most


_DEFAULT_INCREMENT_MM = CuttingCase.model_fields["increment_mm"].default


def estimate(case: CuttingCase) -> dict:
    """Nodes, integration points, peak memory (MB) and run time (h) expected of a case."""
    nodes, most = estimated_nodes(case)
    points = 0.95 * nodes * case.quadrature_order**2
    support = (case.d_max / 1.5) ** 2
    memory = BASE_MB + support * (MB_PER_NODE * nodes + MB_PER_POINT * points)
    chips = expected_chips(case)
    seconds = (
        SECONDS_AT_DEFAULT
        * chips
        * theta_cost_factor(case.fibre_angle_deg)
        * support
        * (nodes / DEFAULT_NODES) ** 1.2
        * (case.quadrature_order**2 / 4.0) ** 0.7
        # each increment is a solve at least: the same advance in finer steps costs in proportion
        * (_DEFAULT_INCREMENT_MM / case.increment_mm)
    )
    return {
        "nodes": nodes,
        "most_nodes": most,
        "integration_points": points,
        "memory_mb": memory,
        "hours": seconds / 3600.0,
        "chips": chips,
        "memory_limit_mb": case.max_memory_mb or 0.8 * machine_memory_mb(),
    }


def _big(x: float) -> str:
    return f"about {x:,.0f}" if x < 1e12 else "more than 10^12"


def check_resources(case: CuttingCase) -> None:
    """Refuse (ResourceError) a case that cannot reach its node count at its depth, or whose
    estimated memory or time is above its limit (max_memory_mb, max_hours)."""
    e = estimate(case)
    if case.nodes > 1.05 * e["most_nodes"]:
        raise ResourceError(
            "nodes",
            f"{case.nodes:,} nodes cannot be reached at depth_mm {case.depth_mm:g}: the finest "
            f"cell is depth / 200, which gives at most {_big(e['most_nodes'])} nodes",
            f"ask for at most {e['most_nodes']:,.0f} nodes, or a larger depth_mm",
            option="nodes",
        )
    if e["memory_mb"] > e["memory_limit_mb"]:
        culprit = "nodes" if e["nodes"] <= case.nodes * 1.05 else "depth_mm"
        why = (
            f"{_big(e['nodes'])} nodes"
            if culprit == "nodes"
            else f"depth_mm {case.depth_mm:g} needs {_big(e['nodes'])} nodes (the finest cell is at most the depth)"
        )
        raise ResourceError(
            culprit,
            f"the case would need {_big(e['memory_mb'])} MB of memory ({why}, "
            f"quadrature_order {case.quadrature_order}, d_max {case.d_max:g}); the limit is "
            f"{e['memory_limit_mb']:,.0f} MB",
            "use fewer nodes, a larger depth_mm or a lower quadrature_order, or raise the limit "
            "with max_memory_mb (--set max_memory_mb=...)",
            option=OPTION_NAMES.get(culprit),
        )
    if e["hours"] > case.max_hours:
        chips = f", {e['chips']:g} chip(s)" if e["chips"] > 1 else ""
        raise ResourceError(
            "nodes",
            f"the case would run for about {e['hours']:,.3g} h ({_big(e['nodes'])} nodes, "
            f"quadrature_order {case.quadrature_order}{chips}); the limit max_hours is {case.max_hours:g} h",
            "use fewer nodes, chips or a lower quadrature_order, or raise max_hours (--set max_hours=...)",
            option="nodes",
        )
    # the solver is the host's too: one that is not installed is refused here, not after the build
    resolve_backend(case.linear_solver, symmetric=case.integration != "vci")
