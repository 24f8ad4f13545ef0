"""Shared readers for the U-tube and pile plots: a run's output times, its
parcels and its y-averaged θp on the x–z grid, and its monitors."""
import csv, os, re
import numpy as np
import meshio


def frames(run):
    """[(time, grid file, parcels file)] from series.pvd."""
    text = open(os.path.join(run, "series.pvd")).read()
    ds = re.findall(r'timestep="([^"]+)"[^>]*part="(\d)"[^>]*file="([^"]+)"', text)
    out = {}
    for t, part, f in ds:
        out.setdefault(float(t), [None, None])[int(part)] = os.path.join(run, f)
    return sorted((t, g, p) for t, (g, p) in out.items())


def frame_at(run, t):
    """The output frame nearest to time t."""
    return min(frames(run), key=lambda f: abs(f[0] - t))


def parcels(path):
    m = meshio.read(path)
    return m.points, {k: np.asarray(v) for k, v in m.point_data.items()}


def theta_xz(path):
    """(x centres, z centres, θp[x, z] averaged over y, open fraction[x, z])."""
    m = meshio.read(path)
    hexes = m.cells_dict["hexahedron"]
    c = m.points[hexes].mean(axis=1)
    xs, ys, zs = (np.unique(np.round(c[:, a], 9)) for a in range(3))
    ix = np.searchsorted(xs, np.round(c[:, 0], 9))
    iz = np.searchsorted(zs, np.round(c[:, 2], 9))
    th = np.zeros((len(xs), len(zs))); op = np.zeros_like(th)
    np.add.at(th, (ix, iz), np.asarray(m.cell_data["theta_p"][0]).ravel())
    np.add.at(op, (ix, iz), np.asarray(m.cell_data["open_fraction"][0]).ravel())
    return xs, zs, th / len(ys), op / len(ys)


def monitors(run):
    f = os.path.join(run, "monitors.csv")
    if not os.path.exists(f):
        f += ".partial"
    rows = list(csv.reader(open(f)))
    head = [h.split(" ")[0] for h in rows[0]]
    return {h: np.array([float(r[i]) for r in rows[1:]]) for i, h in enumerate(head)}
