#!/usr/bin/env python3
"""The angle of repose of a pile run (cases/pile_sand.toml,
ci_pile_sand.toml), measured as tests/verify_utube.rs measures it: the free
surface is the θp = ½ θcp contour of the y-averaged θp (highest crossing in
each x column below the bin), and a line is fitted over the middle half of
each slope, between the apex and the plate's edge. Prints the angle at every
output time; plots the surface and the parcels at the given times and the
angle against time, with the friction-off control when given.

usage: plot_pile.py RUN OUT_PREFIX [--control RUN_NO_FRICTION] [--times T1,T2]
Writes OUT_PREFIX_pile.png and OUT_PREFIX_angle.png. Plate x = 2–8 cm, top
z = 1 cm, bin floor z = 5 cm, θcp 0.64 (pile_sand.toml)."""
import argparse, math, os, sys
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from utube_common import frames, frame_at, parcels, theta_xz

ap = argparse.ArgumentParser()
ap.add_argument("run"); ap.add_argument("out")
ap.add_argument("--control")
ap.add_argument("--times", default="1,6")
ap.add_argument("--theta-cp", type=float, default=0.64)
a = ap.parse_args()
X0, X1, TOP, ZMAX = 0.02, 0.08, 0.01, 0.05


def surface(xs, zs, th, level):
    h = zs[1] - zs[0]
    top = np.nonzero(zs < ZMAX)[0][-1]
    out = []
    for i in range(len(xs)):
        z = None
        for k in range(top, -1, -1):
            if th[i, k] >= level:
                z = zs[k] if k == top else zs[k] + h * (th[i, k] - level) / (th[i, k] - th[i, k + 1])
                break
        out.append(z)
    return out


def angle(grid_file):
    xs, zs, th, _ = theta_xz(grid_file)
    s = [(x, TOP if z is None else z) for x, z in zip(xs, surface(xs, zs, th, a.theta_cp / 2)) if X0 < x < X1]
    xa, za = max(s, key=lambda e: e[1])
    if za < TOP + (zs[1] - zs[0]):
        return None, s
    res = []
    for edge in (X0, X1):
        lo, hi = sorted((xa + 0.25 * (edge - xa), xa + 0.75 * (edge - xa)))
        pts = [(x, z) for x, z in s if lo <= x <= hi]
        if len(pts) < 3:
            return None, s
        slope = np.polyfit([p[0] for p in pts], [p[1] for p in pts], 1)[0]
        res.append(math.degrees(math.atan(abs(slope))))
    return res, s


runs = [("friction", a.run)] + ([("friction off", a.control)] if a.control else [])
fig2, axa = plt.subplots(figsize=(6, 4))
for label, run in runs:
    ts, ang = [], []
    for t, g, _ in frames(run):
        r, _ = angle(g)
        print(f"{label}: t {t:.2f} s: " + ("no heap" if r is None else f"left {r[0]:.1f}°, right {r[1]:.1f}°, mean {0.5*(r[0]+r[1]):.1f}°"))
        if r is not None:
            ts.append(t); ang.append(0.5 * (r[0] + r[1]))
    axa.plot(ts, ang, "o-", ms=3, label=label)
axa.axhspan(30, 35, color="g", alpha=0.15, label="dry sand 30–35° (targets.md)")
axa.set_xlabel("t [s]"); axa.set_ylabel("angle of repose [°]"); axa.grid(alpha=0.3); axa.legend()
fig2.tight_layout(); fig2.savefig(a.out + "_angle.png", dpi=110)

times = [float(t) for t in a.times.split(",")]
fig, axs = plt.subplots(len(runs), len(times), figsize=(5 * len(times), 2.8 * len(runs)), squeeze=False)
for row, (label, run) in zip(axs, runs):
    for ax, t in zip(row, times):
        tf, g, p = frame_at(run, t)
        x, d = parcels(p)
        ax.scatter(x[:, 0], x[:, 2], s=1, c="tab:orange")
        r, s = angle(g)
        ax.plot([e[0] for e in s], [e[1] for e in s], "k-", lw=1, label="θp = ½ θcp")
        ax.add_patch(plt.Rectangle((X0, 0.005), X1 - X0, 0.005, color="grey", zorder=0))
        ttl = "no heap" if r is None else f"{r[0]:.1f}° / {r[1]:.1f}°"
        ax.set_title(f"{label}, t = {tf:.1f} s: {ttl}", fontsize=9)
        ax.set_xlim(0, 0.1); ax.set_ylim(0, 0.05); ax.set_aspect("equal"); ax.set_xlabel("x [m]")
fig.tight_layout(); fig.savefig(a.out + "_pile.png", dpi=110)
