import numpy as np
import pytest

from efgcut.assembly import Dirichlet, assemble_stiffness, build_region, dirichlet_terms, vector_operator
from efgcut.contact import OPEN, SLIP, STICK, ContactLaw, contact_response, tangent_blocks
from efgcut.cutting.tool import RigidTool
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
    placed = RigidTool.on_plane(0.0, 30.0, R, (0.0, 0.0))  # the arc bottoms out at y = 0 ...
    bottom = placed.apex(0.0) - [0.0, R]
    tool = RigidTool(0.0, 30.0, R, (placed.tip[0] - bottom[0], placed.tip[1] - depth))  # ... now at (0, -depth)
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
