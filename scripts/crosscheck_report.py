"""Writes DOCDIR/crosscheck.md (a `--size full` run) or DOCDIR/crosscheck-ci.md
(the CI size) from a scripts/crosscheck.sh run folder:

    python scripts/crosscheck_report.py OUTDIR DOCDIR

Every number comes from the run folder: crosscheck.json (the command, date,
machine, commit, exit codes), fronts.csv and fronts.md (`cpfd-compare
fronts`), discharge.json and discharge.md (`cpfd-compare discharge`), each
run's run.json (wall and CPU time, cores) and each external run's
export.json `notes` (its differences to cpfd). Nothing is measured here; the
only arithmetic is the ratios to cpfd's numbers and the settling ±10 %
target of issue 6, which has no spec file.
"""

import csv
import json
import sys
from pathlib import Path

NAMES = {
    "cpfd": "cpfd",
    "mppic": "MPPICFoam",
    "two-fluid": "multiphaseEulerFoam",
    "two-phase": "twoPhaseEulerFoam",
    "liggghts": "LIGGGHTS",
}
SETTLING_TARGET = 0.10  # issue 6: interface speeds within 10 % of MPPICFoam's and multiphaseEulerFoam's


def load(path):
    return json.loads(Path(path).read_text()) if Path(path).is_file() else None


def fmt(v, spec, unit=""):
    return "–" if v is None else f"{v:{spec}}{unit}"


def pct(a, b):
    return None if a is None or b is None or b == 0 else 100.0 * (a / b - 1.0)


def display(run):
    """A discharge run's name in the tables: the code's, and the label when
    it is not the code's own (`cpfd-low-fill`: cpfd with LIGGGHTS' fill)."""
    name = NAMES.get(run["code"], run["code"])
    return name if run["label"] == run["code"] else f"{name} (`{run['label']}`)"


def run_json(folder):
    return load(Path(folder) / "run.json") or {}


def settling_section(out, meta):
    lines = [f"## Bimodal settling: `{meta['settling_case']}`", ""]
    f = out / "fronts.csv"
    if not f.is_file():
        return lines + ["No `fronts.csv`: the settling comparison did not run.", ""]
    with open(f, newline="") as fh:
        rows = list(csv.DictReader(fh))
    num = lambda r, k: float(r[k]) * 1e3 if r.get(k) else None  # noqa: E731  m/s -> mm/s
    cpfd = next((r for r in rows if r["code"] == "cpfd"), None)
    lines += [
        "Interface fall speeds fitted by `cpfd-compare fronts` (one rule for every code: the",
        "half-plateau front of each species on the `interfaces` monitor's heights, fitted over",
        "10–70 % of the drop to the final sediment; theory = MLB/Kynch of the same case at the",
        "run's own output times). Upper = clear liquid / small beads, lower = the large beads' front.",
        "",
        "| code | upper [mm/s] | lower [mm/s] | upper vs theory | lower vs theory | upper vs cpfd | lower vs cpfd | wall [s] | CPU [s] | cores |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    theory = None
    for r in rows:
        folder = r["run"]
        rj = run_json(folder)
        up, lo = num(r, "upper_m_s"), num(r, "lower_m_s")
        theory = (num(r, "theory_upper_m_s"), num(r, "theory_lower_m_s"))
        cu = num(cpfd, "upper_m_s") if cpfd else None
        cl = num(cpfd, "lower_m_s") if cpfd else None
        vs_u = "—" if r["code"] == "cpfd" else fmt(pct(up, cu), "+.1f", " %")
        vs_l = "—" if r["code"] == "cpfd" else fmt(pct(lo, cl), "+.1f", " %")
        lines.append(
            f"| {NAMES.get(r['code'], r['code'])} | {fmt(up, '.4f')} | {fmt(lo, '.4f')} | "
            f"{fmt(float(r['upper_error_pct']), '+.1f', ' %')} | "
            f"{fmt(float(r['lower_error_pct']) if r['lower_error_pct'] else None, '+.1f', ' %')} | "
            f"{vs_u} | {vs_l} | {fmt(rj.get('wall_time_s'), '.1f')} | {fmt(rj.get('cpu_time_s'), '.1f')} | "
            f"{fmt(rj.get('cores'), 'd')} |"
        )
    if theory:
        lines.append(
            f"| theory (MLB/Kynch, at the last run's times) | {fmt(theory[0], '.4f')} | {fmt(theory[1], '.4f')} | | | | | | | |"
        )
    lines += [""]
    if cpfd:
        lines += [
            f"Issue 6's settling target, cpfd's speeds within ±{SETTLING_TARGET * 100:.0f} % of MPPICFoam's and of "
            "multiphaseEulerFoam's (no spec file; computed here from the table above):",
            "",
            "| pair | upper: cpfd/other − 1 | lower: cpfd/other − 1 | tolerance | result |",
            "|---|---|---|---|---|",
        ]
        for r in rows:
            if r["code"] == "cpfd":
                continue
            du = pct(num(cpfd, "upper_m_s"), num(r, "upper_m_s"))
            dl = pct(num(cpfd, "lower_m_s"), num(r, "lower_m_s"))
            ok = all(d is not None and abs(d) <= 100 * SETTLING_TARGET for d in (du, dl))
            lines.append(
                f"| cpfd–{NAMES.get(r['code'], r['code'])} | {fmt(du, '+.1f', ' %')} | {fmt(dl, '+.1f', ' %')} | "
                f"±{SETTLING_TARGET * 100:.0f} % | {'pass' if ok else 'FAIL'} |"
            )
        lines.append("")
    lines += [
        f"![interface heights of every code and the theory]({doc_base(meta)}_settling.png)",
        "",
        f"`cpfd-compare fronts` exit code: {meta['fronts_exit_code']}.",
        "",
    ]
    if not meta.get("liggghts_settling"):
        # The simulated time of cpfd's settling run (the case's end, or the
        # script's --end).
        summary = out / "settling" / "cpfd" / "summary.json"
        end = json.loads(summary.read_text()).get("simulated_time") if summary.is_file() else None
        span = f"{sci(end / 3e-6)} DEM steps for {end:g} s" if end else "millions of DEM steps"
        lines += [
            "LIGGGHTS is not in this comparison: with the Davis liquid (66.7 mPa s) its time step is",
            f"limited to ≈ 3 µs (0.2 × the Rayleigh time of a 125 µm bead at E 1 MPa), {span},",
            "which this run did not afford (`scripts/crosscheck.sh --liggghts-settling` adds it).",
            "",
        ]
    return lines


def sci(x):
    """`x` as one significant digit times a power of ten, `3·10⁷`."""
    mant, exp = f"{x:.0e}".split("e")
    sup = str(int(exp)).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))
    return f"{mant}·10{sup}"


def doc_base(meta):
    """The report's file stem: `crosscheck` for the full-size run (issue 6's
    docs/crosscheck.md), `crosscheck-ci` for the CI size; the plots share it."""
    return "crosscheck" if meta.get("size") == "full" else "crosscheck-ci"


def hoppers(meta):
    """The hopper setups of the run: (title, folder, report name, case, spec, exit code, png)."""
    out = [(f"Hopper: `{meta['hopper_case']}` to {meta['hopper_end_s']} s", "hopper", "discharge",
            meta["hopper_case"], meta["hopper_spec"], meta["discharge_exit_code"], f"{doc_base(meta)}_hopper.png")]
    if "grains_case" in meta:
        out.append((f"Hopper, the same grains in every code: `{meta['grains_case']}` to {meta['grains_end_s']} s",
                    "hopper-grains", "discharge-grains", meta["grains_case"], meta["grains_spec"],
                    meta["grains_exit_code"], f"{doc_base(meta)}_hopper_grains.png"))
    return out


def hopper_section(out, meta, setup):
    title, _folder, name, _case, spec, exit_code, png = setup
    lines = [f"## {title}", ""]
    rep = load(out / f"{name}.json")
    if rep is None:
        err = (out / f"{name}.err").read_text() if (out / f"{name}.err").is_file() else ""
        return lines + ["No `discharge.json`: the hopper comparison did not run.", "", "```", err.strip(), "```", ""]
    cpfd = next((r for r in rep["runs"] if r["label"] == "cpfd"), None)
    lines += [
        f"Discharge rate = least-squares slope of the mass below the discharge plane over "
        f"{rep['t_start']}–{rep['t_end']} s (`cpfd-compare discharge --spec {spec}`); Beverloo "
        "with the conical correction at each code's own particle diameter.",
        "",
        "| code | particles / parcels | d [µm] | rate [kg/s] | sub-window rates [kg/s] | spread | Beverloo [kg/s] | vs Beverloo | vs cpfd | wall [s] | CPU [s] | cores |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rep["runs"]:
        f = r["fit"]
        vs = "—" if r["label"] == "cpfd" or cpfd is None else fmt(pct(f["rate"], cpfd["fit"]["rate"]), "+.1f", " %")
        lines.append(
            f"| {display(r)} | {fmt(r['particles'], 'd')} | {r['diameter_m'] * 1e6:.1f} | "
            f"{f['rate']:.5f} | {', '.join(f'{w:.5f}' for w in f['window_rates'])} | {100 * f['spread']:.1f} % | "
            f"{r['beverloo']:.5f} | {100 * r['vs_beverloo']:+.1f} % | {vs} | {fmt(r['wall_s'], '.1f')} | "
            f"{fmt(r['cpu_s'], '.1f')} | {fmt(r['cores'], '.0f')} |"
        )
    lines += [
        "",
        "Spec checks (`cpfd-compare discharge` exits non-zero if one fails):",
        "",
        "| check | a | b | a/b − 1 | tolerance | result |",
        "|---|---|---|---|---|---|",
    ]
    for c in rep["checks"]:
        lines.append(
            f"| {c['kind']} | {c['a']} | {c['b']} | {100 * c['difference']:+.1f} % | "
            + ("report only | — |" if c.get("report_only") else
               f"±{100 * c['tolerance']:.0f} % | {'pass' if c['pass'] else '**FAIL**'} |")
        )
    lines += [
        "",
        f"`cpfd-compare discharge` exit code: {exit_code}.",
        "",
        f"![discharged mass of every code and Beverloo]({png})",
        "",
        "The Beverloo lines start at the gate opening time with zero mass (not fitted to any run);",
        "the shaded band is the fit window.",
        "",
    ]
    if meta["size"] == "ci" and name == "discharge":
        lines += [
            "At CI size LIGGGHTS holds only cpfd's fill below 3 cm (its particle count above), so its",
            "bin is not filled as the others' are; the spec's header says why and what that costs.",
        ]
        low = next((r for r in rep["runs"] if r["label"] == "cpfd-low-fill"), None)
        lig = next((r for r in rep["runs"] if r["label"] == "liggghts"), None)
        if low and lig and cpfd:
            lf, lg = low["fit"]["rate"], lig["fit"]["rate"]
            lines += [
                f"`cpfd-low-fill` is cpfd with that same fill (the case's first fill band, 1–3 cm): it",
                f"discharges at {lf:.5f} kg/s, {pct(lf, lg):+.1f} % of LIGGGHTS' {lg:.5f} kg/s "
                f"({100 * low['vs_beverloo']:+.1f} % of Beverloo at its diameter, LIGGGHTS "
                f"{100 * lig['vs_beverloo']:+.1f} % at its coarse-grained one), where cpfd with the whole fill is "
                f"{pct(cpfd['fit']['rate'], lg):+.1f} % of LIGGGHTS' rate.",
            ]
        lines.append("")
    return lines


def why_hopper(out, meta):
    """Pointers to where the hopper differences are measured (not from this run)."""
    full = meta["size"] == "full"
    lines = [
        "## Why cpfd's hopper rates differ",
        "",
        ("Not measured by this run: the evidence is in" if full else
         "Not measured by this run (but for the reduced-fill LIGGGHTS rate in the table above): the evidence is in"),
        "[docs/validation/hopper.md](validation/hopper.md) (*The fill height and the full-size case*).",
        "cpfd's particle stress carries the whole weight of the fill, and more, down to the orifice",
        "(at rest 1.3–1.4 × the sand's weight, where Janssen's wall friction leaves 0.3–0.5 of it), so",
        "its rate grows with the fill height as a liquid's does (the CI bin with its fill raised from",
        "1.7 to 4.9 bin diameters discharges 87 % faster), and the grain size does not enter it",
        "(Beverloo's `k d`; the same-grains hopper above).",
    ]
    rep = load(out / "discharge.json")
    lig = next((r for r in rep["runs"] if r["label"] == "liggghts"), None) if rep else None
    if full and lig:
        lines += [
            "LIGGGHTS' rate hardly depends on its fill: with the whole fill (the table above) it gives",
            f"{lig['fit']['rate']:.4f} kg/s over {rep['t_start']}–{rep['t_end']} s, against 0.0208 kg/s over",
            "0.35–0.45 s with only the cone filled (4.6 times fewer particles: the CI size,",
            "[docs/crosscheck-ci.md](crosscheck-ci.md)).",
        ]
    else:
        lines += [
            "LIGGGHTS' rate hardly depends on its fill:",
            "with the whole fill (4.6 times the particles of the CI table above, the bin filled to 7.75 cm",
            "instead of the cone alone) it gave 0.0216 kg/s over 0.4–0.9 s (external/README.md), against",
            (f"{lig['fit']['rate']:.4f} kg/s over {rep['t_start']}–{rep['t_end']} s with the reduced fill (this run)."
             if lig else "its rate with the reduced fill in the table above."),
        ]
    lines += [
        "",
        "MPPICFoam's hopper rate is set by a numerical floor, not by the grains (external/README.md,",
        "*MPPICFoam's low rate*): its explicit packing stress lets the resting bed pack far past close",
        "pack (914 of 4560 cells above θp 0.8 at the gate time of the CI hopper, 427 at the 0.9 clip of",
        "`alphaMax`), where the gas drag is ≈ 100× that at θp 0.64. Lowering `alphaMax` from 0.9 to 0.7",
        "(`--alpha-max 0.7`; nothing else changed) takes the CI hopper from −64 % to +54 % of Beverloo,",
        "and the same-grains hopper from −18 % to −68 % (a burst at the gate, then the flow stops);",
        "friction, restitution, limiter and time step move it by at most 6 points. So the cpfd–MPPICFoam",
        "hopper pairs compare cpfd with a packing model that does not hold close pack.",
        "",
    ]
    return lines


def differences(out):
    lines = [
        "## Differences between the codes",
        "",
        "As each exporter recorded them (`export.json` `notes` of each run folder); the setups are in",
        "[external/README.md](../external/README.md).",
        "",
    ]
    for setup in ["settling", "hopper", "hopper-grains"]:
        for label in ["mppic", "two-fluid", "two-phase", "liggghts"]:
            ex = load(out / setup / label / "export.json")
            if ex is None:
                continue
            lines.append(f"**{NAMES[label]}, {setup}:**")
            lines.append("")
            lines += [f"* {n}" for n in ex.get("notes", [])]
            lines.append("")
    return lines


def main():
    out, docs = Path(sys.argv[1]), Path(sys.argv[2])
    meta = load(out / "crosscheck.json")
    lines = [
        "# Cross-code check: cpfd, MPPICFoam, multiphaseEulerFoam and LIGGGHTS",
        "",
        "Generated by `scripts/crosscheck.sh` (do not edit by hand; rerun it). Every number and",
        "plot below is from the one run described here.",
        "",
        f"* command: `{meta['command']}`",
        f"* date: started {meta.get('started', '?')}, finished {meta['date']} "
        f"({meta.get('total_wall_s', '?')} s in all, build included)",
        f"* machine: {meta['nproc']} cores (`nproc`), {meta['cpu_model']}; load average at the end "
        f"{meta['load_average']} (the machine was shared, so wall time can exceed CPU time)",
        f"* commit: {meta['commit']}",
        f"* size: {meta['size']}; every code on one core, one run after the other",
    ]
    if meta["failed_runs"]:
        lines.append(f"* **failed runs:** {', '.join(meta['failed_runs'])}")
    lines.append("")
    lines += settling_section(out, meta)
    for setup in hoppers(meta):
        lines += hopper_section(out, meta, setup)
    lines += why_hopper(out, meta)
    lines += differences(out)
    lines += ["## The tables as the comparison printed them", ""]
    for name in ["fronts.md", "discharge.md", "discharge-grains.md"]:
        p = out / name
        if p.is_file():
            text = [ln for ln in p.read_text().splitlines() if not ln.startswith("wrote ")]
            lines += [f"`{name}`:", ""] + text + [""]
    (docs / f"{doc_base(meta)}.md").write_text("\n".join(lines).rstrip() + "\n")


if __name__ == "__main__":
    main()
