"""Plots of a scripts/crosscheck.sh run, all codes on one set of axes each:

    python scripts/plot_crosscheck.py OUTDIR DOCDIR

(file stem STEM: `crosscheck` for a `--size full` run, `crosscheck-ci` for
the CI size, as the report's)

* DOCDIR/STEM_hopper.png: the discharged mass against time of every
  hopper run (OUTDIR/hopper/<label>/discharge.csv, written by
  `cpfd-compare discharge-series`: the mass below the discharge plane by the
  rule all codes share), with Beverloo's rate (OUTDIR/discharge.json, at each
  code's own diameter) drawn as a line starting at the gate opening time of
  the case (a solid's `remove_at`) with zero mass, and the fit window shaded;
  DOCDIR/STEM_hopper_grains.png the same for the same-grains hopper
  (OUTDIR/hopper-grains/, OUTDIR/discharge-grains.json), when it ran.
* DOCDIR/STEM_settling.png: the interface heights against time of
  every settling run and of the MLB/Kynch theory, as `cpfd-compare fronts
  --series` wrote them (OUTDIR/fronts-series.csv): the heights come from the
  crate's own detection, not from a second implementation here.
"""

import csv
import json
import sys
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from crosscheck_report import doc_base  # noqa: E402  (the report's file stem, one rule)

COLOURS = {
    "cpfd": "tab:blue",
    "cpfd-low-fill": "tab:cyan",
    "mppic": "tab:orange",
    "two-fluid": "tab:green",
    "two-phase": "tab:purple",
    "liggghts": "tab:red",
}
NAMES = {
    "cpfd": "cpfd",
    "cpfd-low-fill": "cpfd, LIGGGHTS' fill (1–3 cm)",
    "mppic": "MPPICFoam",
    "two-fluid": "multiphaseEulerFoam",
    "two-phase": "twoPhaseEulerFoam",
    "liggghts": "LIGGGHTS",
    "theory": "theory (MLB/Kynch)",
}


def seconds(v):
    """A case time: a number [s] or a string such as "0.3 s" / "300 ms"."""
    if isinstance(v, (int, float)):
        return float(v)
    num, unit = v.split()
    return float(num) * {"s": 1.0, "ms": 1e-3}[unit]


def gate_time(case_file):
    scene = tomllib.loads(Path(case_file).read_text())
    times = [seconds(s["remove_at"]) for s in scene.get("solid", []) if "remove_at" in s]
    return min(times) if times else 0.0


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def hopper(out, docs, folder, name, case, png):
    rep = json.loads((out / f"{name}.json").read_text()) if (out / f"{name}.json").is_file() else None
    fig, ax = plt.subplots(figsize=(7, 4.5))
    t_end = 0.0
    for label in ["cpfd", "cpfd-low-fill", "liggghts", "mppic", "two-phase"]:
        f = out / folder / label / "discharge.csv"
        if not f.is_file():
            continue
        rows = read_csv(f)
        t = [float(r["time_s"]) for r in rows]
        m = [1e3 * float(r["discharged_mass_kg"]) for r in rows]
        t_end = max(t_end, t[-1])
        ax.plot(t, m, color=COLOURS[label], label=NAMES[label], ls="--" if label == "cpfd-low-fill" else "-")
    t_gate = gate_time(case)
    if rep is not None:
        ax.axvspan(rep["t_start"], rep["t_end"], color="0.9", zorder=0, label="fit window")
        # One Beverloo line per diameter (cpfd and MPPICFoam share theirs).
        seen = {}
        for r in rep["runs"]:
            key = round(r["diameter_m"] * 1e7)
            who = seen.setdefault(key, (r["beverloo"], r["diameter_m"], []))[2]
            if NAMES.get(r["code"], r["code"]) not in who:
                who.append(NAMES.get(r["code"], r["code"]))
        styles = iter(["k--", "k:", "k-."])
        for w, d, who in seen.values():
            ts = [t_gate, max(t_end, t_gate)]
            ax.plot(
                ts,
                [0.0, 1e3 * w * (ts[1] - t_gate)],
                next(styles),
                label=f"Beverloo {w * 1e3:.1f} g/s at d = {d * 1e6:.0f} µm ({', '.join(who)}), from the gate opening",
            )
    ax.axvline(t_gate, color="0.5", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("discharged mass [g]")
    ax.set_title(f"{case.relative_to(case.parent.parent)}: mass below the discharge plane")
    ax.set_xlim(max(0.0, t_gate - 0.1), max(t_end, t_gate + 0.1))
    ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(docs / png, dpi=120)
    plt.close(fig)


def settling(out, docs, meta):
    f = out / "fronts-series.csv"
    if not f.is_file():
        return
    by_code = {}
    for r in read_csv(f):
        by_code.setdefault(r["code"], []).append(r)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for code, rows in by_code.items():
        colour = "k" if code == "theory" else COLOURS.get(code, None)
        t = [float(r["time_s"]) for r in rows]
        for key, style, which in [("upper_m", "-", "upper"), ("lower_m", "--", "lower")]:
            z = [100.0 * float(r[key]) if r[key] else float("nan") for r in rows]
            lw = 2.5 if code == "theory" else 1.3
            alpha = 0.45 if code == "theory" else 1.0
            ax.plot(t, z, style, color=colour, lw=lw, alpha=alpha,
                    label=f"{NAMES.get(code, code)}, {which}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("interface height [cm]")
    ax.set_title(f"{meta['settling_case']}: upper (—) and lower (- -) interfaces")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(docs / f"{doc_base(meta)}_settling.png", dpi=120)
    plt.close(fig)


def main():
    out, docs = Path(sys.argv[1]), Path(sys.argv[2])
    meta = json.loads((out / "crosscheck.json").read_text())
    meta.setdefault("root", str(Path(__file__).resolve().parent.parent))
    docs.mkdir(parents=True, exist_ok=True)
    root = Path(meta["root"])
    hopper(out, docs, "hopper", "discharge", root / meta["hopper_case"], f"{doc_base(meta)}_hopper.png")
    if "grains_case" in meta:
        hopper(out, docs, "hopper-grains", "discharge-grains", root / meta["grains_case"],
               f"{doc_base(meta)}_hopper_grains.png")
    settling(out, docs, meta)


if __name__ == "__main__":
    main()
