import numpy as np
import pytest

from efgcut.assembly import Dirichlet, assemble_stiffness, build_region, dirichlet_terms, vector_operator
from efgcut.contact import OPEN, SLIP, STICK, ContactLaw, contact_response, tangent_blocks
from efgcut.cutting.tool import RigidTool, ToolPart
from efgcut.discretisation import grid_nodes, structured_cells
from efgcut.material import isotropic
from efgcut.solver import factorize
from efgcut.solver.lowrank import LowRankSolver


def _random_contact(n=200, seed=0, gap_range=(-1e-3, 1e-3), slip_scale=1e-4):
    rng = np.random.default_rng(seed)
    gap = rng.uniform(*gap_range, n)
    ang = rng.uniform(0, 2 * np.pi, n)
    normal = np.column_stack([np.cos(ang), np.sin(ang)])
    slip = rng.normal(scale=slip_scale, size=(n, 2))
    ft_old = rng.normal(scale=0.5, size=n)
    return gap, normal, slip, ft_old


def test_coulomb_cone_and_full_slip():
    law = ContactLaw(alpha_n=1e4, alpha_t=1e4, mu=0.5)
    for scale in (1e-7, 1e-5, 1e-3, 1e-1):  # from sticking to fast slip
        gap, normal, slip, ft_old = _random_contact(slip_scale=scale)
        r = contact_response(gap, normal, np.zeros((len(gap), 2, 2)), slip, ft_old, law)
        active = gap < 0
        assert np.all(np.abs(r.tangential[active]) <= law.mu * r.normal_force[active] * (1 + 1e-12))
        sl = r.status == SLIP
        assert np.allclose(np.abs(r.tangential[sl]), law.mu * r.normal_force[sl])
    # large slip: every contact slips with f_t / f_n = mu, opposing the slip
    gap, normal, slip, _ = _random_contact(slip_scale=1.0)
    r = contact_response(gap, normal, np.zeros((len(gap), 2, 2)), slip, np.zeros(len(gap)), law)
    active = gap < 0
    assert np.all(r.status[active] == SLIP)
    t = normal @ np.array([[0.0, -1.0], [1.0, 0.0]]).T
    assert np.allclose(np.abs(r.tangential[active]) / r.normal_force[active], 0.5)
    assert np.all(r.tangential[active] * np.einsum("ni,ni->n", t[active], slip[active]) < 0)


def test_no_force_when_separated():
    law = ContactLaw(alpha_n=1e4, alpha_t=1e4, mu=0.5)
    gap, normal, slip, ft_old = _random_contact(gap_range=(1e-9, 1e-3))
    r = contact_response(gap, normal, np.zeros((len(gap), 2, 2)), slip, ft_old, law)
    assert np.all(r.force == 0) and np.all(r.tangent == 0) and np.all(r.status == OPEN)


@pytest.mark.parametrize("radius", [0.0, 0.02])
def test_tool_normals_point_out_of_the_tool(radius):
    tool = RigidTool(5.0, 6.0, radius, (1.0, 1.0))
    rng = np.random.default_rng(1)
    p = np.array([1.0, 1.0]) + rng.uniform(-0.1, 0.1, (400, 2))
    q = tool.query(p, 0.0)
    step = 1e-6
    q2 = tool.query(p + step * q.normal, 0.0)
    assert np.all(q2.gap > q.gap)  # moving along n leaves the tool
    assert np.allclose(np.linalg.norm(q.normal, axis=1), 1.0)
    # points ahead of the rake face see its normal (cos g, sin g)
    ahead = np.array([[1.05, 1.05], [1.02, 1.08]])
    assert np.allclose(tool.query(ahead, 0.0).normal, [np.cos(np.deg2rad(5)), np.sin(np.deg2rad(5))])
    # signed distance gradient equals the normal (finite differences)
    h = 1e-7
    grad = np.column_stack(
        [
            (tool.query(p + [h, 0], 0).gap - tool.query(p - [h, 0], 0).gap) / (2 * h),
            (tool.query(p + [0, h], 0).gap - tool.query(p - [0, h], 0).gap) / (2 * h),
        ]
    )
    far = np.abs(q.gap) > 1e-4  # away from the medial axis kinks
    assert np.abs(grad - q.normal)[far].max() < 1e-5


@pytest.mark.parametrize("radius, state", [(0.0, "stick"), (0.0, "slip"), (0.02, "stick"), (0.02, "slip")])
def test_contact_tangent_matches_finite_differences(radius, state):
    """G = -d f / d x of the contact law, with the tool's curvature on the rounded edge."""
    tool = RigidTool(5.0, 6.0, radius, (1.0, 1.0))
    law = ContactLaw(alpha_n=1e4, alpha_t=1e4 if state == "stick" else 1e7, mu=0.5)
    rng = np.random.default_rng(2)
    # points 0.5 um inside the tool: on the rake face, and on the rounded edge when there is one
    pen = 5e-4
    on_face = [
        np.array(tool.tip) + s * tool.rake_dir + (radius + 0.02) * tool.rake_dir - pen * tool.rake_normal
        for s in (0.0, 0.03)
    ]
    bis = tool.rake_normal + tool.clearance_normal
    bis /= np.linalg.norm(bis)
    on_edge = (
        tool.apex(0.0) + (radius - pen) * bis
        if radius > 0
        else np.array(tool.tip) + 0.01 * tool.clearance_dir - pen * tool.clearance_normal
    )
    base = np.array(on_face + [on_edge])
    assert np.all(tool.query(base, 0.0).gap < 0)
    if radius > 0:
        assert tool.query(base, 0.0).on_edge[-1]
    x_old = base + rng.normal(scale=1e-6, size=base.shape)
    ft_old = np.zeros(len(base))

    def force(x):
        q = tool.query(x, 0.0)
        return contact_response(q.gap, q.normal, q.dnormal, x - x_old, ft_old, law)

    r0 = force(base)
    assert np.all(r0.status == (STICK if state == "stick" else SLIP))
    h = 1e-8
    for c in range(2):
        e = np.zeros(2)
        e[c] = h
        fd = (force(base + e).force - force(base - e).force) / (2 * h)
        assert np.allclose(-r0.tangent[:, :, c], fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def _block(n=9, E=1000.0, nu=0.3):
    xs = np.linspace(0.0, 1.0, n)
    region = build_region(grid_nodes(xs, xs), structured_cells(xs, xs), 2.0)
    D = isotropic(E, nu).stiffness()
    tol = 1e-9
    Kd, _ = dirichlet_terms(
        region,
        [
            Dirichlet("right", lambda p, nn: p[:, 0] > 1 - tol, 0.0, "x"),
            Dirichlet("bottom", lambda p, nn: p[:, 1] < tol, 0.0, "y"),
        ],
        E,
        D=D,
    )
    K = (assemble_stiffness(region, D) + Kd).tocsr()
    left = region.nodes[np.abs(region.nodes[:, 0]) < tol]
    return region, K, left, E


def _press(region, K, slaves, law, tool, advance, iters=20, u0=None):
    N = vector_operator(region.shape_functions(slaves, derivatives=False).sparse())
    solver = LowRankSolver(factorize(K), N)
    u = np.zeros(region.n_dof) if u0 is None else u0.copy()
    residuals = []
    for _ in range(iters):
        x = slaves + (N @ u).reshape(-1, 2)
        q = tool.query(x, advance)
        resp = contact_response(q.gap, q.normal, q.dnormal, x - slaves, np.zeros(len(x)), law)
        r = K @ u - N.T @ resp.force.ravel()
        residuals.append(np.linalg.norm(r))
        if residuals[-1] < 1e-11 * max(1.0, np.linalg.norm(N.T @ resp.force.ravel())):
            break
        rows, G = tangent_blocks(resp.tangent, resp.status != OPEN)
        u = u + solver.solve(-r, rows, G)
    return u, resp, residuals


def test_frictionless_flat_tool_pressing_block_matches_analytical_force():
    region, K, left, E = _block()
    # rake angle 0: the rake face is the vertical line x = 0 above the tip at y = -1
    tool = RigidTool(0.0, 6.0, 0.0, (0.0, -1.0))
    law = ContactLaw(alpha_n=1e3 * E, alpha_t=1e3 * E, mu=0.0)
    delta = 1e-3
    u, resp, _ = _press(region, K, left, law, tool, delta)
    force = resp.force[:, 0].sum()
    # uniaxial plane stress, free to expand in y: F = E * delta (unit block, unit thickness)
    assert force == pytest.approx(E * delta, rel=0.01)
    assert np.all(np.abs(resp.force[:, 1]) < 1e-12)


def test_newton_converges_quadratically_on_a_smooth_contact_step():
    """A rounded edge pressing the block: nonlinear through the curvature, active set fixed."""
    region, K, left, E = _block(n=11)
    tool = RigidTool(0.0, 6.0, 0.3, (0.0, 0.2))  # edge radius 0.3 around y = 0.5
    slaves = left[(left[:, 1] > 0.25) & (left[:, 1] < 0.75)]
    law = ContactLaw(alpha_n=10 * E, alpha_t=10 * E, mu=0.0)
    u, resp, _ = _press(region, K, slaves, law, tool, 0.31)
    active = resp.status != OPEN
    assert active.sum() >= 3
    # a small further step from the converged state keeps the active set: Newton's pure regime
    u2, resp2, res = _press(region, K, slaves, law, tool, 0.312, u0=u)
    assert np.array_equal(resp2.status != OPEN, active)
    e = np.array(res)
    # 12 orders of magnitude in at most 4 iterations, and after the first (linear) step each
    # residual stays below C e_k^2 with the C of the first nonlinear step: quadratic convergence
    assert len(e) <= 5 and e[-1] < 1e-12 * e[0], res
    C = e[2] / e[1] ** 2
    assert np.all(e[3:] <= C * e[2:-1] ** 2 * (1 + 1e-9)), res


def test_the_machined_surface_passes_under_the_edge():
    """A point of the material below the cutting plane sees the edge rounded to passing_radius: a
    sharp tool passing a surface point a hair above its path catches it on the rake face (and
    pushes it along); the rounded edge turns it under, with a gap that is continuous."""
    tool = RigidTool(rake_deg=5.0, clearance_deg=6.0, edge_radius=0.0, tip=(0.0, 0.0), passing_radius=0.005)
    point = np.array([[0.001, 2e-6]])  # on the surface, 2 um above the tip's path
    step = 1e-7
    advances = np.arange(0.0009, 0.0011, step)
    full = [tool.query(point, a) for a in advances]
    under = [tool.query(point, a, below=np.array([True])) for a in advances]
    touch = next(k for k, q in enumerate(full) if q.gap[0] <= 0)
    assert full[touch].normal[0, 0] > 0.99  # the rake face, pushing it ahead of the tool
    gaps = np.array([q.gap[0] for q in under])
    assert np.all(np.abs(np.diff(gaps)) <= step * (1 + 1e-6))  # 1-Lipschitz in the advance: no snap
    # it passes under the edge: never more than a hair inside, and then pushed down
    assert gaps.min() > -2e-6
    assert all(q.normal[0, 1] < 0 for q in under if q.gap[0] < 0)
    # behind the edge: the clearance face, as for any point
    behind = np.array([[-0.05, -0.0002]])  # well behind the rounding
    a = tool.query(behind, 0.0)
    b = tool.query(behind, 0.0, below=np.array([True]))
    assert b.gap[0] == pytest.approx(a.gap[0]) and np.allclose(b.normal, a.normal)


def _bottomed_tool(rake_deg, clearance_deg, R, depth):
    """A tool with edge radius R whose arc's lowest point is at (0, -depth)."""
    placed = RigidTool.on_plane(rake_deg, clearance_deg, R, (0.0, 0.0))  # the arc bottoms out at y = 0
    bottom = placed.apex(0.0) - [0.0, R]
    return RigidTool(rake_deg, clearance_deg, R, (placed.tip[0] - bottom[0], placed.tip[1] - bottom[1] - depth))


def _half_plane(nx, ny, width, height, E, nu=0.3):
    """A block [-width/2, width/2] x [-height, 0] clamped at its bottom: deep enough against a
    contact half-width of a few hundredths to stand for a half-plane."""
    xs, ys = np.linspace(-width / 2, width / 2, nx), np.linspace(-height, 0.0, ny)
    region = build_region(grid_nodes(xs, ys), structured_cells(xs, ys), 2.0)
    D = isotropic(E, nu).stiffness()
    bottom = Dirichlet("bottom", lambda p, nn: p[:, 1] < -height + 1e-9, 0.0, "xy")
    Kd, _ = dirichlet_terms(region, [bottom], E, D=D)
    return region, (assemble_stiffness(region, D) + Kd).tocsr()


@pytest.mark.parametrize("depth", [5e-4, 1e-3, 2e-3])
def test_rounded_edge_pressed_into_a_half_plane_matches_hertz(depth):
    """The tool's rounded edge (radius R) pressed frictionless into an elastic half-plane in plane
    stress: Hertz's line contact of a rigid cylinder, p(x) = p0 sqrt(1 - x^2 / b^2) with
    b^2 = 4 P R / (pi E) (Johnson, Contact Mechanics, 1985, sec. 5.6). The half-width is read from
    the contact forces' second moment, sum f x^2 / sum f = b^2 / 4 for that pressure, and held
    against the b that Hertz gives for the total force P the model carries."""
    E, R = 1000.0, 2.0
    region, K = _half_plane(81, 41, 1.0, 0.5, E)
    slaves = np.column_stack([np.linspace(-0.3, 0.3, 601), np.zeros(601)])  # 1 um apart
    tool = _bottomed_tool(0.0, 30.0, R, depth)
    # 1e4 E per unit length of surface: the penetration is 1e-4 of the indentation
    law = ContactLaw(alpha_n=1e4 * E * 1e-3, alpha_t=1e4 * E * 1e-3, mu=0.0)
    u, resp, res = _press(region, K, slaves, law, tool, 0.0, iters=40)
    assert res[-1] < 1e-11 * max(1.0, np.abs(resp.force).sum()), "the contact did not converge"
    f = -resp.force[:, 1]
    assert np.all(f >= 0) and np.abs(resp.force[:, 0].sum()) < 1e-9 * f.sum()  # symmetric, pushing down
    P, x = f.sum(), slaves[:, 0]
    b = 2.0 * np.sqrt((f * x**2).sum() / P)
    assert b == pytest.approx(np.sqrt(4.0 * P * R / (np.pi * E)), rel=0.01)
    assert (resp.status != OPEN).sum() >= 30  # the contact is resolved by many points


def _ln_integral(t):
    """An antiderivative of ln|t|: t ln|t| - t, 0 at t = 0."""
    a = np.abs(t)
    return np.where(a > 0, t * np.log(np.where(a > 0, a, 1.0)) - t, 0.0)


def _punch_on_half_plane(profile, edges, P, E_star, max_iter=100):
    """Frictionless rigid punch of profile h(x) (height above its lowest point) carrying the force P
    (per unit thickness) on an elastic half-plane (Johnson, Contact Mechanics, 1985, sec. 2.2 and
    5.1): the surface sinks by u(x) = -(2 / (pi E*)) int p(s) ln|x - s| ds + C, and in contact
    u(x) = d - h(x) for the punch's approach d (C and d are defined only together in 2D, so the
    force is given). Pressure constant on the panels between `edges` (the integral of ln over a
    panel is closed form), collocated at panel centres; the contact set by active set (drop panels
    pulling, add panels penetrating). Returns the panel centres and the force each panel carries."""
    xc = 0.5 * (edges[:-1] + edges[1:])
    w = np.diff(edges)
    h = profile(xc)
    t = xc[:, None] - edges[None, :]  # from each panel edge to each collocation point
    sink = -(2.0 / (np.pi * E_star)) * (_ln_integral(t[:, :-1]) - _ln_integral(t[:, 1:]))
    active = np.zeros(len(xc), bool)
    active[np.argsort(h)[:8]] = True
    for _ in range(max_iter):
        idx = np.flatnonzero(active)
        A = np.block([[sink[np.ix_(idx, idx)], -np.ones((len(idx), 1))], [w[idx][None], np.zeros((1, 1))]])
        sol = np.linalg.solve(A, np.append(-h[idx], P))
        p = np.zeros(len(xc))
        p[idx] = sol[:-1]
        gap = h - sol[-1] + sink @ p  # punch surface above the sunk half-plane surface
        pulling, penetrating = active & (p < 0), ~active & (gap < 0)
        if not (pulling.any() or penetrating.any()):
            return xc, p * w
        active = (active & ~pulling) | penetrating
    raise AssertionError("the half-plane contact set did not settle")


def test_half_plane_punch_solver_matches_hertz():
    """The half-plane solver on a cylinder x^2 / 2R against Hertz (Johnson, sec. 5.6):
    b^2 = 4 P R / (pi E*), p0 = 2 P / (pi b). On 0.25 um panels the outermost loaded panels' centres
    lie 0.06 um inside +-b, p0 within 7e-6 and the second moment's half-width within 4e-6."""
    E, R, P = 1000.0, 2.0, 0.5
    edges = np.linspace(-0.1, 0.1, 801)  # 0.25 um panels
    x, f = _punch_on_half_plane(lambda x: x**2 / (2 * R), edges, P, E)
    b = np.sqrt(4 * P * R / (np.pi * E))
    assert f.sum() == pytest.approx(P, rel=1e-12)
    carried = x[f > 0]
    assert carried.min() == pytest.approx(-b, abs=0.25e-3) and carried.max() == pytest.approx(b, abs=0.25e-3)
    assert f.max() / 0.25e-3 == pytest.approx(2 * P / (np.pi * b), rel=1e-4)
    assert 2 * np.sqrt((f * x**2).sum() / P) == pytest.approx(b, rel=1e-4)


def _graded_lines(lo, hi, h, before, after, ratio):
    """Grid lines h apart on [lo, hi], their spacing growing by `ratio` outside it, out to `before`
    below lo and `after` above hi."""

    def growing(length):
        if length <= 0:
            return np.zeros(0)
        steps = np.cumsum(h * ratio ** np.arange(1, 400))
        steps = steps[: np.searchsorted(steps, length) + 1]
        return steps * length / steps[-1]

    inner = np.linspace(lo, hi, round((hi - lo) / h) + 1)
    return np.concatenate([lo - growing(before)[::-1], inner, hi + growing(after)])


def _graded_half_plane(h, fine, width, height, E, nu=0.3, ratio=1.15, fine_depth=0.03):
    """A block [-width/2, width/2] x [-height, 0] clamped at its bottom, its nodes h apart over the
    strip `fine` (x0, x1) to fine_depth below the surface and spreading out by `ratio` per line
    beyond: a half-plane around a contact of the strip's size at a few thousand nodes."""
    xs = _graded_lines(*fine, h, width / 2 + fine[0], width / 2 - fine[1], ratio)
    ys = _graded_lines(-fine_depth, 0.0, h, height - fine_depth, 0.0, ratio)
    region = build_region(grid_nodes(xs, ys), structured_cells(xs, ys), 2.0, support="rectangular")
    D = isotropic(E, nu).stiffness()
    bottom = Dirichlet("bottom", lambda p, nn: p[:, 1] < -height + 1e-9, 0.0, "xy")
    Kd, _ = dirichlet_terms(region, [bottom], E, D=D)
    return region, (assemble_stiffness(region, D) + Kd).tocsr()


_FLANK_R, _FLANK_ALPHA = 1.0, 1.0  # edge radius (mm) and clearance angle (deg) of the flank tests


def _edge_and_flank_tool(depth):
    """Rake face (5 deg), edge radius 1 mm and a 1 deg clearance face, the arc's lowest point at
    (0, -depth), and the profile h(x) of its underside above that point: the arc up to its tangent
    point with the flank x_t = -R sin(alpha) behind, the flank's straight line beyond."""
    R, alpha = _FLANK_R, np.deg2rad(_FLANK_ALPHA)
    tool = _bottomed_tool(5.0, _FLANK_ALPHA, R, depth)
    x_t = -R * np.sin(alpha)

    def profile(x):
        arc = R - np.sqrt(R**2 - np.minimum(x**2, R**2))
        return np.where(x < x_t, R * (1 - np.cos(alpha)) + (x_t - x) * np.tan(alpha), arc)

    return tool, profile, x_t


def _surface_points(span=(-0.2, 0.2), spacing=1e-3):
    n = round((span[1] - span[0]) / spacing) + 1
    return np.column_stack([np.linspace(*span, n), np.zeros(n)])


def _moved(region, points, u):
    """Where the material points `points` of the block are at the displacement u."""
    N = vector_operator(region.shape_functions(points, derivatives=False).sparse())
    return points + (N @ u).reshape(-1, 2)


def test_surface_pressed_under_the_edge_springs_back_against_the_flank():
    """The rounded edge with its clearance face pressed frictionless 3 um deep into an elastic
    block (E = 1000 MPa, nu = 0.3, plane stress, 3 x 1.5 mm, clamped at its bottom): the contact
    runs from the arc well onto the flank behind it (to about 3.8 x_t), the surface the edge pushed
    down springing back up against the clearance face. Held against an independent model of the
    same elastic body, a rigid punch of the tool's profile on a half-plane (Johnson, Contact
    Mechanics, 1985, sec. 2.2 and 5.1, `_punch_on_half_plane`; E* = E in plane stress) carrying the
    same total force P:
    - the share of P the flank carries (EFG: the points whose nearest part of the tool is the
      flank; half-plane: the pressure behind x_t): 0.2806 against 0.2809;
    - the contact's ends behind and ahead of the lowest point (EFG: the outermost points in
      contact, 1 um apart; half-plane: the outermost loaded panels, 0.25 um): 0.991 and 0.997 of
      the half-plane's (66 and 36 um);
    - the force's centroid, 4.89 um behind the lowest point against 4.97 um: 0.08 um apart,
      8e-4 of the contact's length;
    - the horizontal force, nil in the half-plane theory (the load's moment int p h' dx =
      -int p u' dx vanishes, the log kernel's derivative being odd), though the flank pushes the
      block back and the arc ahead of the lowest point pushes it on: 3e-7 P, against the 5e-3 P
      the flank alone pushes.
    Nodes 2 um apart over the contact, spreading out beyond; on 4 um nodes the ends come within
    2.4 and 3.1 %. The radius is 10 x the contact's length and the clearance angle 1 deg, as the
    half-plane theory needs: surface slopes small against 1 and the tool's normals near vertical.
    With R = 0.2 mm and alpha = 6 deg (a contact a third of R) the flank's share is about 25 %
    above the theory's."""
    E, depth = 1000.0, 3e-3
    region, K = _graded_half_plane(0.002, (-0.08, 0.05), 3.0, 1.5, E)
    slaves = _surface_points()
    tool, profile, x_t = _edge_and_flank_tool(depth)
    law = ContactLaw(alpha_n=1e4 * E * 1e-3, alpha_t=1e4 * E * 1e-3, mu=0.0)
    u, resp, res = _press(region, K, slaves, law, tool, 0.0, iters=40)
    assert res[-1] < 1e-11 * max(1.0, np.abs(resp.force).sum()), "the contact did not converge"
    f, x = -resp.force[:, 1], slaves[:, 0]
    assert np.all(f >= 0)
    P = f.sum()
    on_flank = tool.query(_moved(region, slaves, u), 0.0).part == ToolPart.FLANK
    touching = x[resp.status != OPEN]
    xb, fb = _punch_on_half_plane(profile, np.linspace(-0.2, 0.2, 1601), P, E)  # 0.25 um panels
    carried = xb[fb > 0]
    assert touching.min() < 3 * x_t  # the contact reaches well onto the flank
    assert f[on_flank].sum() / P == pytest.approx(fb[xb < x_t].sum() / P, rel=0.005)
    assert touching.min() == pytest.approx(carried.min(), rel=0.02)
    assert touching.max() == pytest.approx(carried.max(), rel=0.02)
    length = carried.max() - carried.min()
    assert (f * x).sum() / P == pytest.approx((fb * xb).sum() / P, abs=2e-3 * length)
    assert abs(resp.force[:, 0].sum()) < 1e-5 * P


def test_surface_that_passed_under_the_edge_springs_back_against_the_flank():
    """The tool of the test above slid 40 um along the block at the same depth, in two steps from
    where its lowest point stood over the material point now 40 um behind it: frictionless and
    elastic, the state does not depend on the path, so it reaches the state of pressing straight
    down where it stops (forces within 1e-8), and the point that was under the lowest point has
    passed under the edge and sprung back up against the flank."""
    E, depth = 1000.0, 3e-3
    region, K = _graded_half_plane(0.004, (-0.12, 0.05), 3.0, 1.5, E)
    slaves = _surface_points((-0.13, 0.06), spacing=2e-3)
    tool, _, _ = _edge_and_flank_tool(depth)
    law = ContactLaw(alpha_n=1e4 * E * 2e-3, alpha_t=1e4 * E * 2e-3, mu=0.0)
    passed = np.argmin(np.abs(slaves[:, 0] + 0.04))  # under the lowest point at the start
    u = None
    for advance in (-0.04, -0.02, 0.0):
        u, slid, res = _press(region, K, slaves, law, tool, advance, iters=40, u0=u)
        assert res[-1] < 1e-11 * max(1.0, np.abs(slid.force).sum()), f"no convergence at {advance}"
        part = tool.query(_moved(region, slaves, u), advance).part
        if advance == -0.04:
            assert slid.status[passed] != OPEN and part[passed] == ToolPart.EDGE
    assert slid.status[passed] != OPEN and part[passed] == ToolPart.FLANK
    _, pressed, _ = _press(region, K, slaves, law, tool, 0.0, iters=40)
    assert np.array_equal(slid.status, pressed.status)
    assert np.abs(slid.force - pressed.force).max() < 1e-8 * np.abs(pressed.force).max()
