"""Initial particle set-up: the drop-impact case (the paper's section 3.1), the periodic channel and layer.

Particles are stored fluid first, then wall-on (the plane z = 0; for the channel also z = depth),
then wall-out (``layers`` planes at z = -dx, -2 dx, ...; for the channel's top wall z = depth + dx,
...), each wall-out particle directly outside the wall-on particle it is linked to (the improved
wall; the channel's top wall is the bottom one mirrored).
"""

from dataclasses import dataclass

import numpy as np

FLUID, WALL_ON, WALL_OUT = 0, 1, 2
KIND_NAMES = {FLUID: "fluid", WALL_ON: "wall-on", WALL_OUT: "wall-out"}


@dataclass(frozen=True)
class Layout:
    """Particle positions and bookkeeping of a case.

    x: (N, 3) float64 positions, m; kind: (N,) int8 (FLUID, WALL_ON, WALL_OUT);
    link: (n_wall_out,) int64, index (into the full arrays) of the wall-on particle each wall-out
    particle copies; counts of each kind.
    """

    x: np.ndarray
    kind: np.ndarray
    link: np.ndarray
    n_fluid: int
    n_wall_on: int
    n_wall_out: int

    @property
    def n_total(self) -> int:
        return self.n_fluid + self.n_wall_on + self.n_wall_out

    @property
    def wall_on_slice(self) -> slice:
        return slice(self.n_fluid, self.n_fluid + self.n_wall_on)

    @property
    def wall_out_slice(self) -> slice:
        return slice(self.n_fluid + self.n_wall_on, self.n_total)


def _lattice_offsets(radius_cells: float) -> np.ndarray:
    """Integer offsets (i, j, k) with i^2 + j^2 + k^2 <= radius_cells^2, shape (n, 3)."""
    n = int(np.floor(radius_cells + 1e-9))
    r = np.arange(-n, n + 1)
    i, j, k = np.meshgrid(r, r, r, indexing="ij")
    s = (i * i + j * j + k * k).astype(np.float64)
    # relative tolerance: lattice points that fall exactly on the sphere are inside (docs/numerics.md, "The case")
    inside = s <= radius_cells * radius_cells * (1.0 + 1e-12)
    return np.stack([i[inside], j[inside], k[inside]], axis=1)


def drop_positions(diameter: float, center, dx: float) -> np.ndarray:
    """Fluid lattice centre + dx (i, j, k) clipped to |x - centre| <= D/2, shape (n_fluid, 3), m."""
    offsets = _lattice_offsets(0.5 * diameter / dx)
    return np.asarray(center, dtype=np.float64) + dx * offsets.astype(np.float64)


SHELL_SEED = 12345     # the shells' pseudo-random rotations: fixed, so that a layout is reproducible


def shell_count(diameter: float, dx: float) -> int:
    """Fluid particles of the shell packing: N = round(V_sphere / dx^3)."""
    return int(round(np.pi / 6.0 * diameter ** 3 / dx ** 3))


def drop_positions_shells(diameter: float, center, dx: float) -> np.ndarray:
    """An isotropic packing of the drop (numerics.packing = "shells"), shape (n_fluid, 3), m.

    Concentric shells k = 0 .. K-1 (K = round(D / (2 dx)), spacing a = D / (2 K), close to dx) of
    radius (k + 1/2) a; shell k holds the share of N = :func:`shell_count` particles proportional
    to its volume 4/3 pi ((k + 1)^3 - k^3) a^3 (largest-remainder rounding), spread by a
    Fibonacci spiral, each shell turned by a pseudo-random rotation (uniform on SO(3), fixed seed)
    so that the shells' spirals do not line up. The particle mass rho0 V_sphere / N
    (vesph.simulation.particle_mass) makes the drop's mass exact. The rows are in
    :func:`cell_order` (shell by shell, a particle's neighbours would lie thousands of rows away).
    """
    R = 0.5 * diameter
    K = max(1, int(round(R / dx)))
    N = shell_count(diameter, dx)
    a = R / K
    shell = np.arange(1, K + 1) ** 3 - np.arange(K) ** 3
    share = shell / shell.sum() * N
    counts = np.floor(share).astype(int)
    counts[np.argsort(-(share - counts), kind="stable")[:N - counts.sum()]] += 1
    rng = np.random.default_rng(SHELL_SEED)
    golden = np.pi * (3.0 - np.sqrt(5.0))
    pts = []
    for k, n in enumerate(counts):
        i = np.arange(n) + 0.5
        z = 1.0 - 2.0 * i / n
        rxy = np.sqrt(np.maximum(0.0, 1.0 - z * z))
        th = golden * i
        p = np.stack([rxy * np.cos(th), rxy * np.sin(th), z], axis=1)
        q = rng.normal(size=4)          # a random unit quaternion: a uniform random rotation
        q /= np.linalg.norm(q)
        w, b, c, d = q
        rot = np.array([[w*w + b*b - c*c - d*d, 2*(b*c - w*d), 2*(b*d + w*c)],
                        [2*(b*c + w*d), w*w - b*b + c*c - d*d, 2*(c*d - w*b)],
                        [2*(b*d - w*c), 2*(c*d + w*b), w*w - b*b - c*c + d*d]])
        pts.append((k + 0.5) * a * p @ rot.T)
    x = np.asarray(center, dtype=np.float64) + np.concatenate(pts)
    return x[cell_order(x, ORDER_CELLS * dx)]


ORDER_CELLS = 2.6   # cell edge of cell_order, in dx (about the support 2h = 2.6 dx)


def cell_order(x: np.ndarray, cell: float) -> np.ndarray:
    """The permutation (n,) that puts positions x (n, 3) m in the order of the cubic cells of edge
    ``cell`` (m) that hold them: z-major, then y, then x; within a cell, the given order.

    Neighbours are then close in memory, and the pair passes gather from the cache: at
    dx = 5e-4 the gradient, momentum and shift passes of the shell-packed drop take 49.5, 21.6
    and 66 ms instead of 57, 32 and 78 (benchmarks, docs/performance.md).
    """
    c = np.floor((x - x.min(axis=0)) / cell).astype(np.int64)
    n = c.max(axis=0) + 1
    return np.argsort((c[:, 2] * n[1] + c[:, 1]) * n[0] + c[:, 0], kind="stable")


def _drop(case) -> np.ndarray:
    """The drop's fluid positions of numerics.packing, (n_fluid, 3) m."""
    d, dx = case.drop, case.numerics.dx
    if case.numerics.packing == "shells":
        return drop_positions_shells(d.diameter, d.center, dx)
    return drop_positions(d.diameter, d.center, dx)


def wall_positions(half_width: float, dx: float, layers: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wall-on lattice on z = 0 over |x|, |y| <= half_width (centred on the axis) and its wall-out copies.

    Returns (x_on (n_on, 3), x_out (layers * n_on, 3), link (layers * n_on,)) where link indexes x_on.
    """
    n_half = int(np.floor(half_width / dx + 1e-9))
    r = dx * np.arange(-n_half, n_half + 1, dtype=np.float64)
    gx, gy = np.meshgrid(r, r, indexing="ij")
    x_on = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    n_on = x_on.shape[0]
    x_out = np.concatenate([x_on - np.array([0.0, 0.0, dx * (k + 1)]) for k in range(layers)])
    link = np.tile(np.arange(n_on, dtype=np.int64), layers)
    return x_on, x_out, link


def periodic_plane(origin, length, dx, z) -> np.ndarray:
    """The lattice origin + dx (i + 1/2, j + 1/2) over one periodic box of x, y at height z (m),
    shape (nx * ny, 3); length (2,) m is a whole number of dx."""
    nx, ny = (int(round(length[a] / dx)) for a in (0, 1))
    gx, gy = np.meshgrid(origin[0] + dx * (np.arange(nx) + 0.5),
                         origin[1] + dx * (np.arange(ny) + 0.5), indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, float(z))], axis=1)


def _periodic_layout(case) -> Layout:
    """The channel (two walls) or the layer (one wall, free surface) of case.geometry."""
    dx, dom, layers = case.numerics.dx, case.domain, case.wall.layers
    n_layers = int(round(case.geometry.depth / dx))
    channel = case.geometry.kind == "channel"
    fluid_z = range(1, n_layers) if channel else range(1, n_layers + 1)
    xf = np.concatenate([periodic_plane(dom.origin, dom.length, dx, k * dx) for k in fluid_z])
    walls = [(0.0, -1.0)] + ([(n_layers * dx, 1.0)] if channel else [])   # (z of wall-on, outward)
    x_on = np.concatenate([periodic_plane(dom.origin, dom.length, dx, z) for z, _ in walls])
    n_plane = x_on.shape[0] // len(walls)
    x_out, link = [], []
    for k in range(layers):
        for w, (z, out) in enumerate(walls):
            x_out.append(periodic_plane(dom.origin, dom.length, dx, z + out * dx * (k + 1)))
            link.append(w * n_plane + np.arange(n_plane, dtype=np.int64))
    return _layout(xf, x_on, np.concatenate(x_out), np.concatenate(link))


def _layout(xf, x_on, x_out, link) -> Layout:
    """A Layout of fluid, wall-on and wall-out positions; link indexes x_on."""
    nf, non, nout = xf.shape[0], x_on.shape[0], x_out.shape[0]
    kind = np.concatenate([np.full(nf, FLUID, np.int8), np.full(non, WALL_ON, np.int8),
                           np.full(nout, WALL_OUT, np.int8)])
    return Layout(x=np.concatenate([xf, x_on, x_out]), kind=kind, link=link + nf,
                  n_fluid=nf, n_wall_on=non, n_wall_out=nout)


def build_layout(case) -> Layout:
    """All particles of a :class:`vesph.case.Case`: the drop above the wall, or the periodic
    channel or layer (case.geometry.kind)."""
    if case.geometry.kind != "drop":
        return _periodic_layout(case)
    dx = case.numerics.dx
    xf = _drop(case)
    x_on, x_out, link = wall_positions(case.wall.half_width, dx, case.wall.layers)
    return _layout(xf, x_on, x_out, link)


def particle_mass(case, n_fluid) -> float:
    """The mass of every particle, kg: rho0 dx^3 on a lattice; for the drop's shell packing
    (numerics.packing = "shells") rho0 V_sphere / n_fluid, so that the drop's mass is exact (the
    wall's particles take the same mass)."""
    f, n = case.fluid, case.numerics
    if case.geometry.kind == "drop" and n.packing == "shells":
        return f.rho0 * np.pi / 6.0 * case.drop.diameter ** 3 / n_fluid
    return f.rho0 * n.dx ** 3


def domain_bounds(case) -> tuple[np.ndarray, np.ndarray]:
    """(lo (3,), hi (3,)) m: a fluid particle outside this box has left the domain (a blow-up)."""
    n, w = case.numerics, case.wall
    bottom = -(w.layers + 1) * n.dx
    if case.geometry.kind == "drop":
        lim = w.half_width + 4.0 * n.h
        top = case.drop.center[2] + 2.0 * case.drop.diameter
        return np.array([-lim, -lim, bottom]), np.array([lim, lim, top])
    dom = case.domain
    depth = case.geometry.depth
    top = depth + (w.layers + 1) * n.dx if case.geometry.kind == "channel" else 3.0 * depth
    lo = np.array([dom.origin[0], dom.origin[1], bottom])
    return lo, np.array([lo[0] + dom.length[0], lo[1] + dom.length[1], top])


def count_particles(case) -> dict[str, int]:
    """Particle counts by kind without building the arrays' final form (cheap)."""
    if case.geometry.kind != "drop":
        lay = _periodic_layout(case)
        return {"fluid": lay.n_fluid, "wall-on": lay.n_wall_on, "wall-out": lay.n_wall_out,
                "total": lay.n_total}
    dx = case.numerics.dx
    nf = (shell_count(case.drop.diameter, dx) if case.numerics.packing == "shells"
          else _lattice_offsets(0.5 * case.drop.diameter / dx).shape[0])
    n_side = 2 * int(np.floor(case.wall.half_width / dx + 1e-9)) + 1
    non = n_side * n_side
    nout = non * case.wall.layers
    return {"fluid": nf, "wall-on": non, "wall-out": nout, "total": nf + non + nout}
