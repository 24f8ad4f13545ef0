#!/usr/bin/env python3
"""Pictures of a U-tube run (cases/utube_sand.toml, ci_utube_sand.toml):
the falling sand (parcels in x–z coloured by their fill tag, the walls
grey), the front position against free fall from the shim, the parcels'
kinetic energy, and the final deposit (y-averaged θp), with the friction-off
control beside it when given.

usage: plot_utube.py RUN OUT_PREFIX [--control RUN_NO_FRICTION] [--shim Z] [--open T]
Writes OUT_PREFIX_fall.png, OUT_PREFIX_front.png, OUT_PREFIX_deposit.png.
Defaults: the shim's top z = 8 cm, pulled at 0.1 s (utube_sand.toml)."""
import argparse, os, sys
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from utube_common import frames, frame_at, parcels, theta_xz, monitors

ap = argparse.ArgumentParser()
ap.add_argument("run"); ap.add_argument("out")
ap.add_argument("--control")
ap.add_argument("--shim", type=float, default=0.08)
ap.add_argument("--open", type=float, default=0.1)
ap.add_argument("--times", default="0.1,0.15,0.2,0.25,0.3,0.4")
a = ap.parse_args()
G = 9.81


def walls(ax, grid_file):
    xs, zs, _, op = theta_xz(grid_file)
    h = xs[1] - xs[0]
    ax.imshow((op.T < 0.5), origin="lower", cmap="Greys", vmin=0, vmax=2.5,
              extent=[xs[0] - h / 2, xs[-1] + h / 2, zs[0] - h / 2, zs[-1] + h / 2])


times = [float(t) for t in a.times.split(",")]
fig, axs = plt.subplots(1, len(times), figsize=(2.2 * len(times), 4), sharey=True)
for ax, t in zip(axs, times):
    tf, g, p = frame_at(a.run, t)
    walls(ax, g)
    x, d = parcels(p)
    ax.scatter(x[:, 0], x[:, 2], c=d["tag"], s=1, cmap="coolwarm", vmin=0, vmax=1)
    ax.set_title(f"t = {tf:.2f} s"); ax.set_xlabel("x [m]"); ax.set_aspect("equal")
axs[0].set_ylabel("z [m]")
fig.tight_layout(); fig.savefig(a.out + "_fall.png", dpi=110)

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
runs = [("friction", a.run)] + ([("friction off", a.control)] if a.control else [])
for label, run in runs:
    m = monitors(run)
    ax1.plot(m["time"], m["long_arm_low"], label=f"front (1 % quantile), {label}")
    ax1.plot(m["time"], m["long_arm_high"], "--", label=f"top (99 %), {label}")
    ax2.semilogy(m["time"], np.maximum(m["ke"], 1e-12), label=label)
tt = np.linspace(a.open, a.open + np.sqrt(2 * a.shim / G), 50)
ax1.plot(tt, a.shim - 0.5 * G * (tt - a.open) ** 2, "k:", label="free fall from the shim")
ax1.set_xlabel("t [s]"); ax1.set_ylabel("z in the long arm [m]"); ax1.set_ylim(0, None)
ax1.legend(fontsize=7); ax1.grid(alpha=0.3)
ax2.set_xlabel("t [s]"); ax2.set_ylabel("parcel kinetic energy [J]"); ax2.legend(); ax2.grid(alpha=0.3)
fig.tight_layout(); fig.savefig(a.out + "_front.png", dpi=110)

fig, axs = plt.subplots(len(runs), 1, figsize=(9, 2.6 * len(runs)), squeeze=False)
for ax, (label, run) in zip(axs[:, 0], runs):
    tf, g, _ = frames(run)[-1]
    xs, zs, th, op = theta_xz(g)
    h = xs[1] - xs[0]
    th = np.where(op < 0.5, np.nan, th)
    k = zs < 0.06
    im = ax.imshow(th[:, k].T, origin="lower", vmin=0, vmax=0.64, cmap="viridis",
                   extent=[xs[0] - h / 2, xs[-1] + h / 2, zs[k][0] - h / 2, zs[k][-1] + h / 2])
    ax.set_title(f"{label}: θp at t = {tf:.2f} s (y-averaged)"); ax.set_aspect("equal")
    ax.set_xlabel("x [m]"); ax.set_ylabel("z [m]")
    fig.colorbar(im, ax=ax, shrink=0.8)
fig.tight_layout(); fig.savefig(a.out + "_deposit.png", dpi=110)
