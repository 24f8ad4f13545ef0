#!/usr/bin/env python3
"""Check a cpfd output folder with independent readers.

Usage: check_output.py OUTPUT_DIR [--grid a,b,...] [--parcels a,b,...]

Opens the LAST grid and parcels .vtu listed in OUTPUT_DIR/series.pvd with
meshio and with pyvista (VTK), checks the expected arrays exist with one
value (tuple) per cell/point and finite values; opens results.h5 with h5py
and checks the root attributes and /frames/NNNNNN groups; reads monitors.csv
with the csv module and checks the header has units in brackets.
Exits non-zero with a message on the first failure.
"""
import csv
import math
import os
import re
import sys
import xml.etree.ElementTree as ET

os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")

import h5py  # noqa: E402
import meshio  # noqa: E402
import numpy as np  # noqa: E402
import pyvista as pv  # noqa: E402

GRID_ARRAYS = ["theta_p", "theta_f", "p", "u_f", "tau_p"]
PARCEL_ARRAYS = ["velocity", "diameter", "density", "species", "particles_per_parcel", "id"]


def fail(msg):
    print(f"check_output: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)


def check_array(where, name, arr, n):
    arr = np.asarray(arr)
    check(arr.shape[0] == n, f"{where}: {name} has {arr.shape[0]} entries, expected {n}")
    if arr.dtype.kind == "f":
        check(np.all(np.isfinite(arr)), f"{where}: {name} has non-finite values")


def read_series(folder):
    root = ET.parse(os.path.join(folder, "series.pvd")).getroot()
    check(root.tag == "VTKFile" and root.get("type") == "Collection", "series.pvd is not a VTK Collection")
    coll = root.find("Collection")
    check(coll is not None, "series.pvd has no <Collection>")
    last = {}
    times = []
    for ds in coll.findall("DataSet"):
        for attr in ("timestep", "part", "file"):
            check(ds.get(attr) is not None, f"series.pvd DataSet without {attr}")
        t = float(ds.get("timestep"))
        check(math.isfinite(t), "series.pvd: non-finite timestep")
        part = ds.get("part")
        check(part in ("0", "1"), f"series.pvd: unexpected part {part}")
        path = os.path.join(folder, ds.get("file"))
        check(os.path.isfile(path), f"series.pvd lists missing file {path}")
        if part not in last or t >= last[part][0]:
            last[part] = (t, path)
        times.append(t)
    check("0" in last and "1" in last, "series.pvd needs grid (part 0) and parcels (part 1) entries")
    return last["0"][1], last["1"][1], sorted(set(times))


def check_grid(path, names):
    m = meshio.read(path)
    check(len(m.cells) == 1 and m.cells[0].type == "hexahedron", f"meshio {path}: expected one hexahedron block")
    n_cells = len(m.cells[0].data)
    for name in names:
        check(name in m.cell_data, f"meshio {path}: no cell array {name} (has {list(m.cell_data)})")
        check_array(f"meshio {path}", name, m.cell_data[name][0], n_cells)
    g = pv.read(path)
    check(g.n_cells == n_cells, f"pyvista {path}: {g.n_cells} cells, meshio {n_cells}")
    check(g.n_points == len(m.points), f"pyvista {path}: point count differs from meshio")
    check(g.volume > 0, f"pyvista {path}: grid volume {g.volume} (inverted hexahedra?)")
    for name in names:
        check(name in g.cell_data, f"pyvista {path}: no cell array {name}")
        check_array(f"pyvista {path}", name, g.cell_data[name], g.n_cells)
        check(np.array_equal(np.asarray(g.cell_data[name]), m.cell_data[name][0]),
              f"{path}: {name} differs between pyvista and meshio")
    return n_cells


def vtu_counts_and_arrays(path):
    """(NumberOfPoints, NumberOfCells, {section: [array names]}) from the XML."""
    piece = ET.parse(path).getroot().find("UnstructuredGrid/Piece")
    check(piece is not None, f"{path}: no UnstructuredGrid/Piece")
    arrays = {sec: [a.get("Name") for a in piece.findall(f"{sec}/DataArray")]
              for sec in ("PointData", "CellData", "Points", "Cells")}
    return int(piece.get("NumberOfPoints")), int(piece.get("NumberOfCells")), arrays


def check_parcels(path, names):
    n_xml, n_cells_xml, arrays = vtu_counts_and_arrays(path)
    check(n_xml == n_cells_xml, f"{path}: {n_xml} points but {n_cells_xml} vertex cells")
    for name in names:
        check(name in arrays["PointData"], f"{path}: no PointData array {name}")
    if n_xml == 0:
        # meshio 5.3.5 cannot read any .vtu without cells (IndexError in
        # vtk_cells_from_data; nschloe/meshio#1412, #1022), not even ParaView's
        # own. Check such a file with pyvista (VTK) and the XML only.
        try:
            meshio.read(path)
            print(f"check_output: note: meshio now reads the empty {os.path.basename(path)}")
        except IndexError:
            print(f"check_output: note: {os.path.basename(path)} has 0 parcels; "
                  "meshio cannot read empty .vtu files (meshio#1412), checked with pyvista only")
        g = pv.read(path)
        check(g.n_points == 0 and g.n_cells == 0, f"pyvista {path}: expected an empty grid")
        for name in names:
            check(name in g.point_data, f"pyvista {path}: no point array {name}")
        return 0
    m = meshio.read(path)
    n = len(m.points)
    check(n == n_xml, f"meshio {path}: {n} points, file says {n_xml}")
    check(all(b.type == "vertex" for b in m.cells), f"meshio {path}: expected vertex cells")
    check(sum(len(b.data) for b in m.cells) == n, f"meshio {path}: vertex count != point count")
    for name in names:
        check(name in m.point_data, f"meshio {path}: no point array {name} (has {list(m.point_data)})")
        check_array(f"meshio {path}", name, m.point_data[name], n)
    g = pv.read(path)
    check(g.n_points == n and g.n_cells == n, f"pyvista {path}: {g.n_points} points/{g.n_cells} cells, expected {n}")
    for name in names:
        check(name in g.point_data, f"pyvista {path}: no point array {name}")
        check_array(f"pyvista {path}", name, g.point_data[name], n)
        check(np.array_equal(np.asarray(g.point_data[name]), m.point_data[name]),
              f"{path}: {name} differs between pyvista and meshio")
    return n


def check_pvd_with_pyvista(folder, times):
    r = pv.get_reader(os.path.join(folder, "series.pvd"))
    check(len(r.time_values) == len(times), f"pyvista PVD reader: {len(r.time_values)} times, expected {len(times)}")
    r.set_active_time_value(r.time_values[-1])
    mb = r.read()
    check(mb.n_blocks == 2, f"pyvista PVD reader: {mb.n_blocks} blocks, expected 2 (grid, parcels)")


def check_h5(folder, grid_names, parcel_names, n_cells_last, n_parcels_last, times):
    with h5py.File(os.path.join(folder, "results.h5"), "r") as f:
        for a in ("format", "format_version", "case_name", "solver_version", "origin", "spacing", "cells"):
            check(a in f.attrs, f"results.h5: root attribute {a} missing")
        nx, ny, nz = (int(c) for c in f.attrs["cells"])
        check(nx * ny * nz == n_cells_last, "results.h5: cells attribute disagrees with the grid .vtu")
        frames = f["frames"]
        names = sorted(frames.keys())
        check(names == [f"{i:06d}" for i in range(len(names))], f"results.h5: frame groups {names}")
        check(len(names) == len(times), f"results.h5: {len(names)} frames, series.pvd {len(times)} times")
        for i, gname in enumerate(names):
            g = frames[gname]
            for a in ("time", "step", "case_name", "solver_version"):
                check(a in g.attrs, f"results.h5 /frames/{gname}: attribute {a} missing")
            check(float(g.attrs["time"]) == times[i], f"results.h5 /frames/{gname}: time differs from series.pvd")
            n = int(g.attrs["n_parcels"])
            for name in grid_names:
                d = g["cells"][name]
                check(d.shape[:3] == (nz, ny, nx), f"results.h5 {d.name}: shape {d.shape}")
                check(np.all(np.isfinite(d[()])), f"results.h5 {d.name}: non-finite values")
                check("unit" in d.attrs, f"results.h5 {d.name}: no unit")
            check(g["parcels"]["position"].shape == (n, 3), "results.h5: parcels/position shape")
            for name in parcel_names:
                d = g["parcels"][name]
                check(d.shape[0] == n, f"results.h5 {d.name}: shape {d.shape}, {n} parcels")
                check("unit" in d.attrs, f"results.h5 {d.name}: no unit")
        check(int(frames[names[-1]].attrs["n_parcels"]) == n_parcels_last,
              "results.h5: last frame parcel count differs from the parcels .vtu")


def check_monitors(folder):
    with open(os.path.join(folder, "monitors.csv"), newline="") as fh:
        rows = list(csv.reader(fh))
    check(len(rows) >= 1, "monitors.csv is empty")
    header = rows[0]
    check(header[0] == "time [s]", f"monitors.csv: first column {header[0]!r}")
    for h in header:
        check(re.fullmatch(r".+ \[[^\[\]]*\]", h) is not None, f"monitors.csv: column {h!r} has no [unit]")
    for r in rows[1:]:
        check(len(r) == len(header), f"monitors.csv: row {r} has {len(r)} fields, header {len(header)}")
        [float(x) for x in r]
    return len(rows) - 1


def main(argv):
    args = argv[1:]
    if not args:
        fail("usage: check_output.py OUTPUT_DIR [--grid a,b] [--parcels a,b]")
    folder = args[0]
    grid_names, parcel_names = GRID_ARRAYS, PARCEL_ARRAYS
    i = 1
    while i < len(args):
        if args[i] == "--grid":
            grid_names = [s for s in args[i + 1].split(",") if s]
        elif args[i] == "--parcels":
            parcel_names = [s for s in args[i + 1].split(",") if s]
        else:
            fail(f"unknown argument {args[i]}")
        i += 2
    for f in os.listdir(folder):
        check(not (f.endswith(".partial") or f.endswith(".tmp")), f"leftover file {f}")
    grid, parcels, times = read_series(folder)
    n_cells = check_grid(grid, grid_names)
    n_parcels = check_parcels(parcels, parcel_names)
    check_pvd_with_pyvista(folder, times)
    check_h5(folder, grid_names, parcel_names, n_cells, n_parcels, times)
    n_rows = check_monitors(folder)
    print(f"check_output: OK {folder}: {len(times)} times, last grid {os.path.basename(grid)} "
          f"({n_cells} cells), last parcels {os.path.basename(parcels)} ({n_parcels} parcels), "
          f"{n_rows} monitor rows")


if __name__ == "__main__":
    main(sys.argv)
