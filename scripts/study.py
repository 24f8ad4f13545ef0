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
the ladder; and the CI hopper (cases/ci_hopper_sand.toml, to 0.55 s) over
three grid spacings (3.33, 2.5, 2 mm), four parcel counts (2, 4, 8, 16 per
cell; three seeds at 8) and three time-step limits (0.5, 0.25, 0.125 ms),
its error being that of the discharge rate fitted over 0.35–0.55 s against
Beverloo's correlation and against the finest grid's run. Each run's error is that of the fitted interface speeds against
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


HOPPER_CASE = Path("cases/ci_hopper_sand.toml")
# (cells across the 4 cm box, parcels per cell, max_dt [s], seed); 12 × 36
# cells is 3.33 mm, 16 × 48 (the case) 2.5 mm, 20 × 60 2 mm.
HOPPER_BASE = {"nx": 16, "ppc": 8, "max_dt": 5e-4, "seed": 1}
HOPPER_GRIDS = [12, 16, 20]
HOPPER_PPCS = [2, 4, 8, 16]
HOPPER_SEEDS = [1, 2, 3]
HOPPER_DTS = [5e-4, 2.5e-4, 1.25e-4]
HOPPER_END = 0.55
# The fit window: 50 ms after the gate opens at 0.3 s to the end; three
# sub-windows of 0.1 s for the steadiness.
HOPPER_FIT = (0.35, 0.55)
HOPPER_WINDOWS = [(0.35, 0.45), (0.40, 0.50), (0.45, 0.55)]


def beverloo():
    """Beverloo's rate with Rose & Tanaka's conical correction for the CI
    hopper (ci_hopper_sand.toml's header and docs/validation/hopper.md): C
    0.58, k 1.5, bulk density 0.64 × 2760 kg/m³, the sieve curve's
    volume-mean diameter 364.9 µm, orifice 1 cm, cone half-angle 30°,
    φd 45°: W = C ρb √g (D0 − k d)^2.5 (tan θ tan φd)^−0.35."""
    rho_b = 0.64 * 2760.0
    corr = (math.tan(math.radians(30.0)) * math.tan(math.radians(45.0))) ** -0.35
    return 0.58 * rho_b * math.sqrt(9.81) * (0.01 - 1.5 * 364.9e-6) ** 2.5 * corr


def hopper_derive(text, nx, ppc, max_dt, seed):
    """The hopper case text with the ladder's keys replaced."""
    nz = 3 * nx
    subs = [
        (r"^cells = \[16, 16, 48\].*$", f"cells = [{nx}, {nx}, {nz}]"),
        (r'^max_dt = "0.5 ms"$', f"max_dt = {max_dt}"),
        (r"^seed = 1$", f"seed = {seed}"),
        (r'^end = "1.3 s"$', f"end = {HOPPER_END}"),
        (r'^interval = "0.1 s"$', 'interval = "0.1 s"\nvtu = false\nhdf5 = false'),
    ]
    for pat, rep in subs:
        text, n = re.subn(pat, rep, text, flags=re.M)
        if n != 1:
            sys.exit(f"study: `{pat}` found {n} times in {HOPPER_CASE}: adapt scripts/study.py")
    text, n = re.subn(r"^parcels_per_cell = 8$", f"parcels_per_cell = {ppc}", text, flags=re.M)
    if n != 4:
        sys.exit(f"study: {n} `parcels_per_cell` lines in {HOPPER_CASE}, expected 4: adapt scripts/study.py")
    return text


def fit_rate(t, m, a, b):
    """Least-squares slope of the hopper's mass over [a, b], as a discharge rate [kg/s]."""
    pts = [(x, y) for x, y in zip(t, m) if a - 1e-9 <= x <= b + 1e-9]
    n = len(pts)
    mx = sum(x for x, _ in pts) / n
    my = sum(y for _, y in pts) / n
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    sxy = sum((x - mx) * (y - my) for x, y in pts)
    return -sxy / sxx


def timed_run(cpfd, case, rundir, name):
    """`cpfd run CASE` into `rundir` under `/usr/bin/time -v`: its
    summary.json, the peak resident memory [MiB] and the process's wall time
    [s]; exits the study when the run fails."""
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
    return summ, rss / 1024.0, time.time() - t0


def hopper_name(nx, ppc, max_dt, seed):
    return f"hopper_nx{nx}_ppc{ppc}_dt{max_dt * 1e3:g}ms_seed{seed}"


def run_hopper_point(cpfd, out, text, nx, ppc, max_dt, seed):
    name = hopper_name(nx, ppc, max_dt, seed)
    case = out / "cases" / f"{name}.toml"
    case.write_text(hopper_derive(text, nx, ppc, max_dt, seed))
    rundir = out / "runs" / name
    result = out / "runs" / f"{name}.json"
    if result.is_file():
        return json.loads(result.read_text())
    summ, rss_mib, wall_process = timed_run(cpfd, case, rundir, name)
    rows = (rundir / "monitors.csv").read_text().splitlines()
    head = [h.split(" ")[0] for h in rows[0].split(",")]
    it, im = head.index("time"), head.index("in_hopper")
    data = [r.split(",") for r in rows[1:]]
    t = [float(r[it]) for r in data]
    m = [float(r[im]) for r in data]
    rate = fit_rate(t, m, *HOPPER_FIT)
    windows = [fit_rate(t, m, a, b) for a, b in HOPPER_WINDOWS]
    r = {
        "name": name,
        "nx": nx,
        "h_mm": 40.0 / nx,
        "ppc": ppc,
        "max_dt": max_dt,
        "seed": seed,
        "rate": rate,
        "windows": windows,
        "spread": (max(windows) - min(windows)) / rate,
        "err_beverloo": 100.0 * (rate / beverloo() - 1.0),
        "wall": summ["wall_time"],
        "wall_process": wall_process,
        "steps": summ["steps"],
        "parcel_steps": summ["parcel_steps"],
        "parcels": summ["parcels_present"],
        "dt_max": summ["dt_max"],
        "dt_min": summ["dt_min"],
        "rss_mib": rss_mib,
    }
    result.write_text(json.dumps(r, indent=1))
    print(
        f"study: {name}: {rate:.4f} kg/s ({r['err_beverloo']:+.1f} % of Beverloo), "
        f"{r['wall']:.1f} s wall, {r['parcel_steps']:.3e} parcel-steps, {r['rss_mib']:.1f} MiB",
        flush=True,
    )
    return r


HOPPER_HEADER = (
    "| h (cells across the box) | parcels per cell | `max_dt` (Δt taken, smallest–largest) | seed "
    "| rate [kg/s] | vs Beverloo | vs finest grid | window spread | wall [s] | parcel-steps | steps "
    "| peak RSS [MiB] |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def hopper_row(r, ref):
    return (
        f"| {r['h_mm']:.3g} mm ({r['nx']}) | {r['ppc']} | {r['max_dt'] * 1e3:g} ms "
        f"({r['dt_min'] * 1e3:.3g}–{r['dt_max'] * 1e3:.3g} ms) | {r['seed']} | {r['rate']:.4f} "
        f"| {r['err_beverloo']:+.1f} % | {100.0 * (r['rate'] / ref - 1.0):+.1f} % "
        f"| {100.0 * r['spread']:.1f} % | {r['wall']:.1f} | {r['parcel_steps']:.3e} | {r['steps']} "
        f"| {r['rss_mib']:.1f} |"
    )


def hopper_section(w, cpfd, out, docs):
    """Runs the hopper ladders and writes their section; returns the runs."""
    text = HOPPER_CASE.read_text()
    pts = {}

    def point(nx=HOPPER_BASE["nx"], ppc=HOPPER_BASE["ppc"], max_dt=HOPPER_BASE["max_dt"], seed=HOPPER_BASE["seed"]):
        key = (nx, ppc, max_dt, seed)
        if key not in pts:
            pts[key] = run_hopper_point(cpfd, out, text, nx, ppc, max_dt, seed)
        return pts[key]

    grids = [point(nx=nx) for nx in HOPPER_GRIDS]
    parcels = [point(ppc=ppc) for ppc in HOPPER_PPCS]
    seeds = [point(seed=s) for s in HOPPER_SEEDS]
    dts = [point(max_dt=dt) for dt in HOPPER_DTS]
    allp = list(pts.values())
    ref = grids[-1]["rate"]
    bev = beverloo()

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for label, sel, mk in [
        ("grid ladder", grids, "s"),
        ("parcel ladder", parcels, "o"),
        ("seeds (base point)", seeds, "x"),
        ("Δt ladder", dts, "^"),
    ]:
        ax.scatter([r["wall"] for r in sel], [abs(r["err_beverloo"]) for r in sel], marker=mk, label=label, alpha=0.7)
        bx.scatter(
            [r["wall"] for r in sel], [abs(100.0 * (r["rate"] / ref - 1.0)) + 0.1 for r in sel], marker=mk, label=label, alpha=0.7
        )
    ax.set_ylabel("|rate − Beverloo| / Beverloo [%]")
    bx.set_ylabel("|rate − finest grid's| / finest grid's [%] (+0.1)")
    for a, title in [(ax, "against Beverloo"), (bx, "against the 2 mm grid")]:
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_xlabel("wall time [s] (one thread)")
        a.set_title(f"ci_hopper_sand: {title}")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(docs / "accuracy-vs-cost-hopper.png", dpi=120)

    sd = stats([r["rate"] for r in seeds])
    w("## The hopper")
    w("")
    w(
        f"**Case**: [`cases/ci_hopper_sand.toml`](../cases/ci_hopper_sand.toml) — sand in air "
        "discharging through a 1 cm orifice of a 30° cone (docs/validation/hopper.md), run to "
        f"{HOPPER_END} s (the gate opens at 0.3 s), field output off. **Rate**: the least-squares "
        f"slope of the `in_hopper` monitor (the solids mass above the orifice) over "
        f"{HOPPER_FIT[0]}–{HOPPER_FIT[1]} s, as `cpfd-compare discharge` fits it (the window of the "
        "cross-check specs); *window spread* is the range of the rates fitted over "
        + ", ".join(f"{a}–{b}" for a, b in HOPPER_WINDOWS)
        + " s relative to it. **References**: Beverloo's correlation with Rose & Tanaka's "
        f"conical correction, {bev:.4f} kg/s (C 0.58, k 1.5, the case's volume-mean diameter "
        "364.9 µm and bulk density 0.64 × 2760 kg/m³), and the run on the finest grid (2 mm), "
        f"{ref:.4f} kg/s. Ladders from the case (2.5 mm, 8 parcels per cell, `max_dt` 0.5 ms, "
        "seed 1), one knob at a time; the seed changes the fill's parcel positions and sizes."
    )
    w("")
    w("### Grid spacing")
    w("")
    w(HOPPER_HEADER)
    for r in grids:
        w(hopper_row(r, ref))
    w("")
    e = [abs(r["rate"] - bev) for r in grids]
    p = [order(grids[i]["rate"] - ref, grids[i + 1]["rate"] - ref, grids[i]["h_mm"] / grids[i + 1]["h_mm"]) for i in range(1)]
    toward = e[0] > e[1] > e[2]
    w(
        ("The rate converges toward Beverloo's" if toward else "The rate does not converge toward Beverloo's")
        + ": its distance from Beverloo's rate is "
        + ", ".join(f"{x:.4f}" for x in e)
        + " kg/s from the coarsest to the finest grid"
        + (
            "."
            if toward
            else " (for the two-sided stress force, hopper.md, *Grid spacing, stress scale and "
            "grain size*, measured why: the particle stress drops to the orifice's value over "
            "one cell, and a finer grid sharpens that drop)."
        )
        + " Against the finest run the observed order between 3.33 and 2.5 mm is "
        f"{p[0]:.2f} (nan where the difference changes sign; with three grids the finest run "
        "is itself the reference, so this order says how fast the rate settles, not that it "
        "settles on the right value)."
    )
    w("")
    w("### Parcel count and seeds")
    w("")
    w(HOPPER_HEADER)
    for r in parcels + [r for r in seeds if r is not parcels[2]]:
        w(hopper_row(r, ref))
    w("")
    w(
        f"Over three seeds at the base point the rate is {sd[0]:.4f} ± {sd[1]:.4f} kg/s "
        f"({100.0 * sd[1] / sd[0]:.1f} % standard deviation): a difference between two single runs "
        "below about twice that is statistical. The rate against the parcel count: "
        + ", ".join(f"{r['ppc']} per cell {r['rate']:.4f}" for r in parcels)
        + " kg/s."
    )
    w("")
    w("### Time step")
    w("")
    w(HOPPER_HEADER)
    for r in dts:
        w(hopper_row(r, ref))
    w("")
    dmax = max(abs(r["rate"] / dts[0]["rate"] - 1.0) for r in dts)
    w(
        f"Lowering `max_dt` from 0.5 to 0.125 ms changes the rate by at most {100.0 * dmax:.1f} % "
        f"(compare the seed scatter, {100.0 * sd[1] / sd[0]:.1f} %) at "
        f"{dts[-1]['wall'] / dts[0]['wall']:.1f}× the cost."
    )
    w("")
    w("![Hopper: error against wall time, against Beverloo and against the finest grid](accuracy-vs-cost-hopper.png)")
    w("")
    def falls(rows):
        err = [abs(r["err_beverloo"]) for r in rows]
        return all(a > b for a, b in zip(err, err[1:]))

    dt_helps = falls(dts)
    knobs = [("a finer grid", toward), ("more parcels", falls(parcels)), ("a smaller Δt", dt_helps)]
    helps = [n for n, h in knobs if h]
    hurts = [n for n, h in knobs if not h]
    w(
        "For a hopper the recommendation differs from the settling column's: the *engineering* "
        f"grid (4 cells across the orifice) at the case's `max_dt` gives "
        f"{parcels[2]['err_beverloo']:+.0f} % of Beverloo here. "
        + (
            "Of the three knobs, only " + " and ".join(helps) + " brings the rate toward Beverloo's "
            f"(`max_dt` {HOPPER_DTS[-1] * 1e3:g} ms: {dts[-1]['err_beverloo']:+.0f} %)"
            if helps
            else "No knob brings the rate toward Beverloo's"
        )
        + ("; " + " and ".join(hurts) + (" do not" if len(hurts) > 1 else " does not") + " (the tables above)" if hurts else "")
        + ". "
    )
    everyone = grids + parcels + seeds + dts
    errs = [r["err_beverloo"] for r in everyone]
    lo, hi = min(errs), max(errs)
    span = f"over the ladders the rate lies between {lo:+.0f} % and {hi:+.0f} % of Beverloo's"
    if lo > 0:
        bound = (
            f"The rate is not converged in the knobs ({span}), and every setting is above "
            "Beverloo's: until the model error is fixed (docs/validation/hopper.md) a hopper "
            "rate from cpfd is an upper bound"
            + (
                f"; the smallest `max_dt` of this ladder comes closest ({dts[-1]['err_beverloo']:+.0f} %)."
                if dt_helps
                else ", and the cheapest setting that reproduces the finest run's rate within the seed scatter is the one to use."
            )
        )
    elif hi < 0:
        bound = (
            f"The rate is not converged in the knobs ({span}), and every setting is below "
            "Beverloo's: a hopper rate from cpfd is a lower bound until the model error is fixed "
            "(docs/validation/hopper.md)."
        )
    else:
        bound = (
            f"The rate is not converged in the knobs: {span}, on both sides of it, so it is "
            "neither an upper nor a lower bound, and one run's agreement with Beverloo is not "
            "evidence of accuracy: where a rate matters, run two settings of each knob and "
            "report the spread (docs/validation/hopper.md)."
        )
    w(bound)
    w("")
    w(
        "And the study's case holds a short fill (1.7 bin diameters above its cone): the rate grows "
        "with the fill height, as a liquid's does (docs/validation/hopper.md, *The fill height and "
        "the full-size case*, not from this study: the same bin filled three times as high "
        "discharges 87 % faster, the full-size `hopper_sand.toml` at +78 % of Beverloo), so no "
        "setting above gives the rate of another fill."
    )
    w("")
    return allp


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
    summ, rss_mib, wall_process = timed_run(cpfd, case, rundir, name)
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
        "wall_process": wall_process,
        "steps": summ["steps"],
        "parcel_steps": summ["parcel_steps"],
        "parcels": summ["parcels_present"],
        "dt_max": summ["dt_max"],
        "rss_mib": rss_mib,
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
        "Generated by `scripts/study.sh` (this file, `accuracy-vs-cost.png`, `accuracy-vs-cost-hopper.png` and "
        "`runs/study/results.json`) from runs of the current code; the last run took "
        "@TOTAL@ min of wall time on this 2-core machine shared with other work "
        "(up to three other jobs at a time: wall times are indicative only; parcel-steps and "
        "steps are exact)."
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
    hop = hopper_section(w, cpfd, out, docs)
    total += sum(r["wall_process"] for r in hop)
    (out / "results.json").write_text(json.dumps(allp + hop, indent=1))
    doc = "\n".join(lines).replace("@TOTAL@", f"{total / 60:.1f}")
    (docs / "accuracy-vs-cost.md").write_text(doc + "\n")
    print(f"study: {len(allp) + len(hop)} runs in {total / 60:.1f} min; wrote {docs / 'accuracy-vs-cost.md'}")


if __name__ == "__main__":
    main()
