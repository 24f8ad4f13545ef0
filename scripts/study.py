"""The accuracy-against-cost study (issue 7), run by scripts/study.sh.

Runs the CI-sized bimodal settling case (cases/ci_settling_davis.toml) over a
ladder of resolutions, each a derived case file written to OUT/cases/:

* grid spacing: 20, 40, 80 cells up the 10 cm column (5, 2.5, 1.25 mm),
  each with three seeds;
* parcel count: 8 + 4, 27 + 8, 64 + 27, 125 + 64 parcels per cell (small +
  large beads), each with three seeds (the diameters are sampled);
* time step: `time.max_dt` 50 ms (above the solver's own viscous limit,
  h²/(4 ν Σ 1/h²) = 20.7 ms at 2.5 mm, which then sets it), 10 ms, 2.5 ms;

plus the three presets of `cpfd check` (src/presets.rs) where not already on
the ladder. Each run's error is that of the fitted interface speeds against
the polydisperse settling theory of the same case
(`examples/settling_theory --compare`: MLB + Kynch, the `interfaces`
monitor's rule on both sides, docs/validation/sedimentation.md); its cost is
the wall time, parcel-steps and steps (summary.json) and the peak resident
memory (/usr/bin/time -v). Writes OUT/results.json, docs/accuracy-vs-cost.md
and docs/accuracy-vs-cost.png.

    python scripts/study.py CPFD THEORY OUT DOCS
"""
import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

CASE = Path("cases/ci_settling_davis.toml")
BASE = {"nz": 40, "ppc": (64, 27), "max_dt": 0.05, "seed": 11}
GRIDS = [20, 40, 80]
PPCS = [(8, 4), (27, 8), (64, 27), (125, 64)]
SEEDS = [11, 12, 13]
DTS = [0.05, 0.01, 0.0025]
# The presets of src/presets.rs, as ladder points: (name, nz, ppc, max_dt).
PRESETS = [
    ("quick look", 20, (8, 4), 0.05),
    ("engineering", 40, (64, 27), 0.05),
    ("converged", 80, (125, 64), 0.05),
]


def derive(text, nz, ppc, max_dt, seed):
    """The case text with the ladder's keys replaced (each must be found once)."""
    subs = [
        (r"^cells = \[1, 1, 40\]$", f"cells = [1, 1, {nz}]"),
        (r'^max_dt = "50 ms"$', f"max_dt = {max_dt}"),
        (r"^seed = 11$", f"seed = {seed}"),
        # No field output: the study measures the solver, not the writers.
        (r"^vtu = true$", "vtu = false"),
        (r"^hdf5 = true$", "hdf5 = false"),
    ]
    for pat, rep in subs:
        text, n = re.subn(pat, rep, text, flags=re.M)
        if n != 1:
            sys.exit(f"study: `{pat}` found {n} times in {CASE}: adapt scripts/study.py")
    # The fills' parcel counts, small beads first, then large.
    counts = iter(ppc)
    text, n = re.subn(
        r"^parcels_per_cell = (64|27)$", lambda m: f"parcels_per_cell = {next(counts)}", text, flags=re.M
    )
    if n != 2:
        sys.exit(f"study: {n} `parcels_per_cell` lines in {CASE}, expected 2: adapt scripts/study.py")
    return text


def name_of(nz, ppc, max_dt, seed):
    return f"nz{nz}_ppc{ppc[0]}+{ppc[1]}_dt{max_dt * 1e3:g}ms_seed{seed}"


def run_point(cpfd, theory, out, text, nz, ppc, max_dt, seed):
    name = name_of(nz, ppc, max_dt, seed)
    case = out / "cases" / f"{name}.toml"
    case.write_text(derive(text, nz, ppc, max_dt, seed))
    rundir = out / "runs" / name
    result = out / "runs" / f"{name}.json"
    if result.is_file():
        return json.loads(result.read_text())
    check = subprocess.run([cpfd, "check", case], capture_output=True, text=True, check=True)
    per_parcel = [float(m) for m in re.findall(r"\(([0-9.e+]+) per parcel\)", check.stdout)]
    t0 = time.time()
    tv = subprocess.run(
        ["/usr/bin/time", "-v", cpfd, "run", case, "--out", rundir, "--force", "--quiet"],
        capture_output=True,
        text=True,
    )
    if tv.returncode != 0:
        sys.exit(f"study: {name} failed:\n{tv.stderr}")
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", tv.stderr).group(1))
    summ = json.loads((rundir / "summary.json").read_text())
    cmp = subprocess.run([theory, case, "--compare", rundir], capture_output=True, text=True)
    if cmp.returncode != 0:
        sys.exit(f"study: comparing {name} failed:\n{cmp.stderr}")
    err = {}
    for side in ("upper", "lower"):
        m = re.search(
            side + r": run ([0-9.]+) mm/s .* theory ([0-9.]+) mm/s error ([-+0-9.]+) %", cmp.stdout
        )
        err[side] = float(m.group(3))
        err[side + "_run_mm_s"] = float(m.group(1))
        err[side + "_theory_mm_s"] = float(m.group(2))
    r = {
        "name": name,
        "nz": nz,
        "h_mm": 100.0 / nz,
        "ppc": list(ppc),
        "max_dt": max_dt,
        "seed": seed,
        "real_per_parcel": per_parcel,
        "err_upper": err["upper"],
        "err_lower": err["lower"],
        "error": 0.5 * (abs(err["upper"]) + abs(err["lower"])),
        "speeds": err,
        "wall": summ["wall_time"],
        "wall_process": time.time() - t0,
        "steps": summ["steps"],
        "parcel_steps": summ["parcel_steps"],
        "parcels": summ["parcels_present"],
        "dt_max": summ["dt_max"],
        "rss_mib": rss / 1024.0,
    }
    result.write_text(json.dumps(r, indent=1))
    print(
        f"study: {name}: error upper {r['err_upper']:+.2f} % lower {r['err_lower']:+.2f} %, "
        f"{r['wall']:.1f} s wall, {r['parcel_steps']:.3e} parcel-steps, {r['rss_mib']:.1f} MiB",
        flush=True,
    )
    return r


def runs_table(w, groups):
    w(HEADER)
    for v in groups:
        for r in v:
            w(fmt_row(r))
    w("")


def pareto(points):
    """The points no other point beats in both cost (wall) and error."""
    front = []
    for p in sorted(points, key=lambda p: (p["wall"], p["error"])):
        if not front or p["error"] < front[-1]["error"]:
            front.append(p)
    return front


def fmt_row(r):
    return (
        f"| {r['nz']} ({r['h_mm']:.3g} mm) | {r['ppc'][0]} + {r['ppc'][1]} "
        f"({r['real_per_parcel'][0]:.1f} / {r['real_per_parcel'][1]:.1f}) | {r['max_dt'] * 1e3:g} ms "
        f"({r['dt_max'] * 1e3:.3g} ms) | {r['seed']} | {r['err_upper']:+.2f} % | {r['err_lower']:+.2f} % "
        f"| {r['error']:.2f} % | {r['wall']:.1f} | {r['parcel_steps']:.3e} | {r['steps']} | {r['rss_mib']:.1f} |"
    )


HEADER = (
    "| cells up (h) | parcels per cell, small + large (real per parcel) | `max_dt` (largest Δt taken) "
    "| seed | upper error | lower error | mean abs error | wall [s] | parcel-steps | steps | peak RSS [MiB] |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|"
)


def stats(v):
    m = sum(v) / len(v)
    s = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))
    return m, s


def seed_cells(v):
    """Table cells of a set of seeds: upper and lower mean ± std, mean abs error."""
    mu_u, s_u = stats([r["err_upper"] for r in v])
    mu_l, s_l = stats([r["err_lower"] for r in v])
    me = sum(r["error"] for r in v) / len(v)
    return f"{mu_u:+.2f} ± {s_u:.2f} % | {mu_l:+.2f} ± {s_l:.2f} % | {me:.2f} %", s_l


def order(e_coarse, e_fine, ratio=2.0):
    if e_coarse == 0 or e_fine == 0 or (e_coarse > 0) != (e_fine > 0):
        return float("nan")
    return math.log(abs(e_coarse) / abs(e_fine)) / math.log(ratio)


def main():
    cpfd, theory, out, docs = sys.argv[1], sys.argv[2], Path(sys.argv[3]), Path(sys.argv[4])
    (out / "cases").mkdir(parents=True, exist_ok=True)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    text = CASE.read_text()
    t_start = time.time()
    pts = {}

    def point(nz, ppc, max_dt, seed=BASE["seed"]):
        key = (nz, tuple(ppc), max_dt, seed)
        if key not in pts:
            pts[key] = run_point(cpfd, theory, out, text, nz, ppc, max_dt, seed)
        return pts[key]

    grids = {nz: [point(nz, BASE["ppc"], BASE["max_dt"], s) for s in SEEDS] for nz in GRIDS}
    grid = [grids[nz][0] for nz in GRIDS]
    parcels = {ppc: [point(BASE["nz"], ppc, BASE["max_dt"], s) for s in SEEDS] for ppc in PPCS}
    dts = [point(BASE["nz"], BASE["ppc"], dt) for dt in DTS]
    presets = [(n, point(nz, ppc, dt)) for n, nz, ppc, dt in PRESETS]
    allp = list(pts.values())
    total = sum(r["wall_process"] for r in allp)
    (out / "results.json").write_text(json.dumps(allp, indent=1))

    # The plot: error against wall time, every run, the Pareto front.
    front = pareto(allp)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, sel, mk in [
        ("grid ladder (3 seeds)", [r for v in grids.values() for r in v], "s"),
        ("parcel ladder (3 seeds)", [r for v in parcels.values() for r in v], "o"),
        ("Δt ladder", dts, "^"),
        ("presets", [r for _, r in presets], "*"),
    ]:
        ax.scatter([r["wall"] for r in sel], [r["error"] for r in sel], marker=mk, label=label, alpha=0.7)
    ax.plot([r["wall"] for r in front], [r["error"] for r in front], "k--", lw=1, label="Pareto front")
    for n, r in presets:
        ax.annotate(n, (r["wall"], r["error"]), textcoords="offset points", xytext=(5, 5), fontsize=8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time [s] (one thread of a 2-core machine)")
    ax.set_ylabel("mean |error| of the two interface speeds [%]")
    ax.set_title("ci_settling_davis: error against theory vs cost")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(docs / "accuracy-vs-cost.png", dpi=120)

    # Observed order in grid spacing: of the seed means of the errors
    # against the exact theory.
    gm = {
        k: [stats([r[k] for r in grids[nz]])[0] for nz in GRIDS] for k in ("err_upper", "err_lower", "error")
    }
    p_up = [order(gm["err_upper"][i], gm["err_upper"][i + 1]) for i in range(2)]
    p_low = [order(gm["err_lower"][i], gm["err_lower"][i + 1]) for i in range(2)]
    p_mean = [order(gm["error"][i], gm["error"][i + 1]) for i in range(2)]

    lines = []
    w = lines.append
    w("# Accuracy against cost")
    w("")
    w(
        "Generated by `scripts/study.sh` (this file, `accuracy-vs-cost.png` and "
        f"`runs/study/results.json`) from runs of the current code; the last run took "
        f"{total / 60:.1f} min of wall time on this 2-core machine shared with other work "
        "(wall times are indicative to ±30 %)."
    )
    w("")
    w(
        "**Case**: [`cases/ci_settling_davis.toml`](../cases/ci_settling_davis.toml) — bimodal "
        "glass beads settling in water–glycerol (Davis, Herbolzheimer & Acrivos 1982), 10 cm "
        "column, 100 s. **Reference**: the polydisperse hindered-settling theory (MLB + Kynch) "
        "of the same case, measured on both sides by the `interfaces` monitor's rule "
        "([validation/sedimentation.md](validation/sedimentation.md)); the error is that of the "
        "fitted fall speed of the upper (small-bead) and lower (large-bead) interface, and "
        "*mean abs error* their mean absolute value. **Cost**: `summary.json`'s wall time, "
        "steps and parcel-steps (parcels × steps), and the peak resident memory of the process "
        "(`/usr/bin/time -v`). Field output is off in the derived cases."
    )
    w("")
    w(
        "Ladders, each varying one knob from the CI case (40 cells up, 64 + 27 parcels per "
        "cell, `max_dt` 50 ms, seed 11): three grid spacings, four parcel counts with three "
        "seeds each (the bead diameters are sampled, so the seed changes the realisation), "
        "three time-step limits. The solver's own limits cap Δt: the explicit viscous limit "
        "h²/(4 ν Σ 1/h²) is 62 ms at 5 mm, 20.7 ms at 2.5 mm and 5.2 ms at 1.25 mm, so "
        "`max_dt` 50 ms means *the stable step*; the column 'largest Δt taken' shows it."
    )
    w("")
    w("## Grid spacing")
    w("")
    runs_table(w, grids.values())
    w("| cells up | upper: mean ± std over seeds | lower: mean ± std | mean abs error, mean |")
    w("|---|---|---|---|")
    for nz in GRIDS:
        w(f"| {nz} | {seed_cells(grids[nz])[0]} |")
    w("")
    w(
        "Observed order p = log₂(|ē(h)| / |ē(h/2)|) of the seed-mean errors against the exact "
        f"theory: upper interface {p_up[0]:.2f} (5 → 2.5 mm), {p_up[1]:.2f} (2.5 → 1.25 mm); "
        f"lower {p_low[0]:.2f}, {p_low[1]:.2f}; mean abs error {p_mean[0]:.2f}, {p_mean[1]:.2f} "
        "(nan where the mean error changes sign; negative: the error grows on refinement). "
        "Compare the differences between the rows with the spread over seeds: where they are "
        "of the same size, the grid is converged to within the parcel statistics and no "
        "asymptotic order can be read off."
    )
    w("")
    w("## Parcel count")
    w("")
    runs_table(w, parcels.values())
    w(
        "| parcels per cell | parcels | upper: mean ± std over seeds | lower: mean ± std | "
        "mean abs error, mean | std × √parcels (lower) |"
    )
    w("|---|---|---|---|---|---|")
    for ppc in PPCS:
        v = parcels[ppc]
        cells, s_l = seed_cells(v)
        n = v[0]["parcels"]
        w(f"| {ppc[0]} + {ppc[1]} | {n} | {cells} | {s_l * math.sqrt(n):.0f} |")
    w("")
    scaled = [seed_cells(parcels[ppc])[1] * math.sqrt(parcels[ppc][0]["parcels"]) for ppc in PPCS]
    w(
        "Statistical convergence: the spread over seeds of a Monte-Carlo estimate falls as "
        "N^−½ in the parcel count N, so the last column would be constant; measured "
        f"{min(scaled):.0f}–{max(scaled):.0f} (a standard deviation from three seeds is itself "
        "uncertain by about ±50 %). The mean error converges to the bias of the grid and Δt "
        "of the ladder's base point."
    )
    w("")
    w("## Time step")
    w("")
    runs_table(w, [dts])
    w("## Error against cost")
    w("")
    w("![Error against wall time for every run; the dashed line is the Pareto front](accuracy-vs-cost.png)")
    w("")
    w(
        "Pareto front (no other run is both cheaper and more accurate). It runs through single "
        "runs, so it is partly the luck of a seed: the seed means of the tables above are the "
        "fair comparison."
    )
    w("")
    runs_table(w, [front])
    w("## Recommended settings")
    w("")
    w(
        "`cpfd check CASE` prints which preset a case is closest to (src/presets.rs), "
        "comparing its cells along the longest axis and parcels per occupied cell (distance in "
        "octaves), and reports its `max_dt` against the solver's stable step at the start "
        "(not matched: all presets take the solver's own step, see Δt below). "
        "Measured on this case:"
    )
    w("")
    w(
        "| preset | cells up | parcels per cell | largest Δt taken | mean abs error | upper / lower "
        "| wall [s] | parcel-steps |"
    )
    w("|---|---|---|---|---|---|---|---|")
    for n, r in presets:
        w(
            f"| {n} | {r['nz']} | {r['ppc'][0]} + {r['ppc'][1]} | {r['dt_max'] * 1e3:.3g} ms | "
            f"{r['error']:.2f} % | {r['err_upper']:+.2f} / {r['err_lower']:+.2f} % | {r['wall']:.1f} | "
            f"{r['parcel_steps']:.3e} |"
        )
    w("")
    q, e, c = (r for _, r in presets)
    sd_q = stats([r["err_lower"] for r in parcels[(8, 4)]])[1]
    sd_e = stats([r["err_lower"] for r in parcels[(64, 27)]])[1]

    def z(a, b):
        """Largest difference of the seed means of two sets, upper or lower,
        in units of its standard error."""
        zs = []
        for k in ("err_upper", "err_lower"):
            (ma, sa), (mb, sb) = stats([r[k] for r in a]), stats([r[k] for r in b])
            zs.append(abs(ma - mb) / math.sqrt((sa * sa + sb * sb) / len(SEEDS)))
        return max(zs)

    def mean_abs(v):
        return sum(r["error"] for r in v) / len(v)

    z_grid, z_ppc = z(grids[40], grids[80]), z(parcels[(64, 27)], parcels[(125, 64)])
    same = z_grid < 2 and z_ppc < 2
    w(
        f"* **quick look** (≈ 20 cells along the longest axis, ≈ 12 parcels per cell, the "
        f"solver's Δt): {q['error']:.1f} % mean error in {q['wall']:.1f} s — for checking a "
        f"set-up; single runs with 8 + 4 parcels per cell scatter by ±{sd_q:.1f} % (std of the "
        "lower interface's error over seeds at 40 cells)."
    )
    w(
        f"* **engineering** (≈ 40 cells, ≈ 90 parcels per cell, the solver's Δt; the CI case): "
        f"{e['error']:.1f} % in {e['wall']:.0f} s; its seed scatter (std of the lower "
        f"interface's error {sd_e:.1f} %) is the size of the remaining error."
    )
    w(
        f"* **converged** (≈ 80 cells, ≈ 190 parcels per cell, the solver's Δt): "
        f"{c['error']:.1f} % in {c['wall']:.0f} s. The seed means at 40 and 80 cells differ "
        f"by {z_grid:.1f} standard errors, those at 64 + 27 and 125 + 64 parcels per cell by "
        f"{z_ppc:.1f}: "
        + (
            "both ladders have stopped changing within the parcel statistics at the "
            "engineering setting, and on this case the finer preset is not more accurate — "
            "the remaining 1–3 % are the parcel statistics and the bias of the model and the "
            "front rule against the theory, not resolution. The preset is one step beyond "
            "that point on both ladders, for flows with finer structure than this column's."
            if same
            else "at least one ladder still changes beyond the engineering setting (by more "
            "than two standard errors), "
            + (
                "toward the theory: the finer preset is the more accurate one."
                if mean_abs(grids[80]) < mean_abs(grids[40])
                else "but not toward the theory (mean abs error over seeds "
                f"{mean_abs(grids[40]):.1f} % at 40 cells, {mean_abs(grids[80]):.1f} % at 80): the "
                "finer preset checks that a result does not depend on the resolution; on this "
                "case it is not more accurate, and the finer grid's fronts scatter more between "
                "seeds at the same parcels per cell."
            )
        )
    )
    dmax = max(abs(r["err_upper"] - dts[0]["err_upper"]) + abs(r["err_lower"] - dts[0]["err_lower"]) for r in dts)
    w(
        f"* **Δt**: `max_dt` below the stable step changed the errors by at most {dmax:.2f} "
        "percentage points (the Δt ladder) at up to "
        f"{dts[-1]['wall'] / dts[0]['wall']:.0f}× the cost: every preset keeps the solver's own "
        "limits."
    )
    w("")
    (docs / "accuracy-vs-cost.md").write_text("\n".join(lines) + "\n")
    print(f"study: {len(allp)} runs in {total / 60:.1f} min; wrote {docs / 'accuracy-vs-cost.md'}")


if __name__ == "__main__":
    main()
