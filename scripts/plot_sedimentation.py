"""Plots of the Davis sedimentation validation (scripts/validate-sedimentation.sh).

Reads OUT/<hindrance>/monitors.csv (the `fronts` interfaces monitor),
OUT/theory_<hindrance>.csv and the parcels of the default-law run, and writes
DOCS/sedimentation_fronts.png and DOCS/sedimentation_parcels.png.
"""
import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import meshio  # noqa: E402
import numpy as np  # noqa: E402

LAWS = [
    ("gidaspow_ettehadieh", "Gidaspow–Ettehadieh θf^−2.65", "C0"),
    ("richardson_zaki", "Richardson–Zaki θf^−4", "C1"),
    ("barnea_mizrahi", "Barnea–Mizrahi", "C2"),
]


def read(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    head = rows[0]
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    return head, data


def col(head, data, key):
    i = next(i for i, h in enumerate(head) if key in h)
    return data[:, i]


def main(out, docs):
    out, docs = Path(out), Path(docs)
    fig, ax = plt.subplots(figsize=(7, 5))
    for law, label, color in LAWS:
        head, d = read(out / law / "monitors.csv")
        t = d[:, 0]
        ax.plot(t, 100 * col(head, d, "_upper ["), "o", ms=3, color=color, label=f"{label}: run")
        ax.plot(t, 100 * col(head, d, "_lower ["), "s", ms=3, color=color, mfc="none")
        ax.plot(t, 100 * col(head, d, "_sediment ["), "^", ms=2, color=color, alpha=0.5)
        th, td = read(out / f"theory_{law}.csv")
        ax.plot(td[:, 0], 100 * td[:, 1], "-", color=color, lw=1, label=f"{label}: theory")
        ax.plot(td[:, 0], 100 * td[:, 2], "--", color=color, lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("height [cm]")
    ax.set_title("Davis et al. (1982) bimodal settling: upper (●), lower (□) interface, sediment (▲)")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(docs / "sedimentation_fronts.png", dpi=130)

    # The three regions: parcels of the default-law run at the middle output.
    import re

    run = out / LAWS[0][0]
    pvd = (run / "series.pvd").read_text()
    frames = [
        (float(t), f)
        for t, f in re.findall(r'timestep="([^"]+)"[^>]*file="(parcels_[^"]+)"', pvd)
    ]
    t_frame, name = frames[len(frames) // 2 + 1] if len(frames) > 2 else frames[-1]
    m = meshio.read(run / name)
    x, z = m.points[:, 0], m.points[:, 2]
    sp = np.asarray(m.point_data["species"]).ravel()
    fig, ax = plt.subplots(figsize=(3.2, 7))
    for s, name, color in [(0, "small", "C0"), (1, "large", "C3")]:
        k = sp == s
        ax.scatter(100 * x[k], 100 * z[k], s=1, color=color, label=name)
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("z [cm]")
    ax.set_title(f"parcels at t = {t_frame:.0f} s (one cell across:\nthe lattice columns of the initial fill)", fontsize=7)
    ax.legend(fontsize=7, markerscale=5, loc="upper right")
    fig.tight_layout()
    fig.savefig(docs / "sedimentation_parcels.png", dpi=130)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
