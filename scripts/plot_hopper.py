#!/usr/bin/env python3
"""Plots a hopper run's monitors: discharged mass against time with the
Beverloo line (conical-hopper correction), and the gas pressure at the axis
probes against the air column ρf g (H − z).

usage: plot_hopper.py RUN_DIR OUT.png [--d0 M] [--d M] [--open S] [--height M] [--rho-f KG/M3]
Defaults are those of cases/ci_hopper_sand.toml (D0 1 cm, volume-mean
diameter 364.9 µm, gate at 0.3 s, domain top 12 cm)."""
import argparse, csv, glob, math, os
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

ap = argparse.ArgumentParser()
ap.add_argument("run"); ap.add_argument("out")
ap.add_argument("--d0", type=float, default=0.01)
ap.add_argument("--d", type=float, default=364.9e-6)
ap.add_argument("--open", type=float, default=0.3)
ap.add_argument("--height", type=float, default=0.12)
ap.add_argument("--rho-f", type=float, default=1.2, help="gas density [kg/m³] (air, 20 °C)")
a = ap.parse_args()
f = os.path.join(a.run, "monitors.csv")
if not os.path.exists(f):
    f = f + ".partial"
rows = list(csv.reader(open(f)))
head = [h.split(" ")[0] for h in rows[0]]
data = {h: [float(r[i]) for r in rows[1:]] for i, h in enumerate(head)}
t = data["time"]
# Beverloo (targets.md): C 0.58, k 1.5, bulk density 0.64 × 2760 kg/m³,
# conical correction (tan 30° tan 45°)^−0.35.
g, rho_b = 9.81, 0.64 * 2760.0
w = 0.58 * rho_b * math.sqrt(g) * (a.d0 - 1.5 * a.d) ** 2.5
w *= (math.tan(math.radians(30)) * math.tan(math.radians(45))) ** -0.35
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
ax1.plot(t, [-x for x in data["orifice_flux"]], label="cpfd: through the tube")
ax1.plot([a.open, t[-1]], [0, w * (t[-1] - a.open)], "k--", label=f"Beverloo × cone ({w*1e3:.1f} g/s)")
ax1.set_xlabel("t [s]"); ax1.set_ylabel("discharged mass [kg]"); ax1.legend(); ax1.grid(alpha=0.3)
for h in head:
    if h.startswith("p_z") and h.endswith("cm"):
        # Probe names give the height: p_z<cm>cm, "_" for the decimal point.
        z = float(h[3:-2].replace("_", ".")) / 100
        ax2.plot(t, data[h], label=h)
        ax2.axhline(a.rho_f * g * (a.height - z), color=ax2.lines[-1].get_color(), ls=":", lw=1)
ax2.axvline(a.open, color="k", lw=0.8)
ax2.set_ylim(-5, 10); ax2.set_xlabel("t [s]"); ax2.set_ylabel("gas pressure [Pa] (dotted: air column)")
ax2.legend(fontsize=8); ax2.grid(alpha=0.3)
fig.tight_layout(); fig.savefig(a.out, dpi=110)
print(f"wrote {a.out}; Beverloo (cone) {w:.5f} kg/s")
