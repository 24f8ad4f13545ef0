#!/usr/bin/env python3
"""Writes docs/performance.md from the raw results of scripts/bench.sh.

    scripts/bench_report.py OUT_DIR REPORT.md

Every number in the report comes from OUT_DIR (the run just made); the only
constants here are the per-parcel byte counts of the kernels, counted from
the code (BYTES below, with what each term is), and the issue's targets.
Standard library only.
"""
import json
import math
import os
import re
import sys

# Targets of issue 8.
TARGET_MPPIC_RATIO = 10.0
TARGET_BW_FRACTION = 1.0 / 3.0
TARGET_BYTES_PER_PARCEL = 200.0
TARGET_LIGGGHTS_RATIO = 100.0

# Bytes each kernel streams per parcel and step from the parcel arrays
# (src/particles/mod.rs: pos, vel [f64; 3]; diameter, np f64; species u32;
# the solver's per-step dprime f64 and accel [f64; 3]; exited bool), counted
# from src/solver/mod.rs. A parcel's grid values (8 nodes per lattice) are
# gathered from arrays of the grid, which for these grids stay in cache
# when parcels are ordered by cell; they are listed apart and not counted
# against memory bandwidth.
BYTES = {
    "deposit": {
        "what": "map_to_grid: two passes over the parcels (the cell lattice, then "
        "the three face lattices at once, `Deposit::run_multi`), "
        "each reading pos 24, diameter 8, np 8, species 4 (+ vel 24 on the faces)",
        "stream": 2 * (24 + 8 + 8 + 4) + 24,
        "grid": "4 lattices × 8 nodes: open fraction (8 B) and 2–3 deposited "
        "quantities (read-modify-write, 16 B each) into per-chunk buffers",
    },
    "push": {
        "what": "push: reads pos 24, vel 24, species 4, D' 8, accel 24; writes pos 24, "
        "vel 24, exited 1",
        "stream": 24 + 24 + 4 + 8 + 24 + 24 + 24 + 1,
        "grid": "3 face lattices × 8 nodes × (u, ∇p, ∇p old, open fraction) = 768 B",
    },
    "forces": {
        "what": "forces: gather pass reads pos 24, vel 24, diameter 8, species 4 and "
        "writes D' 8, accel 24; then one deposit pass reading pos, vel, diameter, np, "
        "species, D', accel (100)",
        "stream": 24 + 24 + 8 + 4 + 8 + 24 + 100,
        "grid": "gather: 3 face lattices × 8 × (u, ∇p, ∇τ) + 8 θf; deposit: 3 × 8 × 5 "
        "quantities read-modify-write",
    },
}


def read(path, default=None):
    try:
        with open(path) as f:
            return f.read()
    except OSError:
        return default


def read_json(path):
    t = read(path)
    return json.loads(t) if t else None


def kv(path):
    d = {}
    for line in (read(path, "") or "").splitlines():
        if "=" in line:
            k, v = line.split("=", 1)
            d[k.strip()] = v.strip()
    return d


def gnu_time(path):
    """Peak RSS [B], user+sys [s], wall [s] from /usr/bin/time -v."""
    t = read(path)
    if not t:
        return None
    r = {}
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", t)
    r["rss"] = int(m.group(1)) * 1024 if m else None
    u = re.search(r"User time \(seconds\): ([\d.]+)", t)
    s = re.search(r"System time \(seconds\): ([\d.]+)", t)
    r["cpu"] = float(u.group(1)) + float(s.group(1)) if u and s else None
    w = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", t)
    if w:
        parts = [float(p) for p in w.group(1).split(":")]
        sec = 0.0
        for p in parts:
            sec = sec * 60 + p
        r["wall"] = sec
    return r


def check_info(path):
    """Cells, parcels and the memory estimate printed by `cpfd check`."""
    t = read(path, "") or ""
    r = {}
    m = re.search(r"= (\d+) cells", t)
    r["cells"] = int(m.group(1)) if m else None
    r["parcels"] = sum(int(x) for x in re.findall(r": (\d+) parcels", t)) or None
    m = re.search(r"memory estimate: ([\d.]+) MiB \((\d+) B per parcel, (\d+) B per cell\)", t)
    if m:
        r["est_mib"], r["est_pp"], r["est_pc"] = float(m.group(1)), int(m.group(2)), int(m.group(3))
    return r


def criterion(root):
    """{(group, function): (mean ns per iteration, throughput dict)}."""
    res = {}
    if not os.path.isdir(root):
        return res
    for group in sorted(os.listdir(root)):
        gdir = os.path.join(root, group)
        if not os.path.isdir(gdir) or group == "report":
            continue
        for fn in sorted(os.listdir(gdir)):
            est = read_json(os.path.join(gdir, fn, "new", "estimates.json"))
            bm = read_json(os.path.join(gdir, fn, "new", "benchmark.json"))
            if est:
                res[(group, fn)] = (est["mean"]["point_estimate"], (bm or {}).get("throughput") or {})
    return res


def fmt(v, digits=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, int):
        return f"{v:,}".replace(",", " ")
    a = abs(v)
    if a == 0:
        return "0"
    if a >= 1e6 or a < 1e-3:
        return f"{v:.{digits}e}"
    if a >= 100:
        return f"{v:.0f}"
    return f"{v:.{digits}g}"


def mega(v):
    return "–" if v is None else f"{v / 1e6:.3g} M"


def table(head, rows):
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def mppic_loop(log):
    """(CPU seconds between the first and last step, steps in between) from log.MPPICFoam."""
    t = read(log, "") or ""
    ex = [float(x) for x in re.findall(r"^ExecutionTime = ([\d.eE+-]+) s", t, re.M)]
    if len(ex) < 2:
        return None, None
    return ex[-1] - ex[0], len(ex) - 1


def mppic_run_loop(d):
    """mppic_loop of a run folder: its log.MPPICFoam, or the sum over the
    stages of a hopper run (stage1/, stage2/: each stage's own first-to-last
    step, so the stage-2 start-up is left out as the stage-1 one is)."""
    if os.path.exists(os.path.join(d, "log.MPPICFoam")):
        return mppic_loop(os.path.join(d, "log.MPPICFoam"))
    stages = sorted(x for x in os.listdir(d) if x.startswith("stage")) if os.path.isdir(d) else []
    cpu = steps = 0
    for st in stages:
        c, n = mppic_loop(os.path.join(d, st, "log.MPPICFoam"))
        if c is None:
            return None, None
        cpu, steps = cpu + c, steps + n
    return (cpu, steps) if stages else (None, None)


def cpfd_case(d):
    s = read_json(os.path.join(d, "run", "summary.json"))
    if not s:
        return None
    tm = gnu_time(os.path.join(d, "time.txt")) or {}
    st = s["stage_seconds"]
    loop = sum(v for k, v in st.items() if k != "output")
    # The stage timers are wall clock; on a loaded machine a thread waits
    # for a core, so their CPU share is taken as the process's CPU / wall.
    scale = tm["cpu"] / tm["wall"] if tm.get("cpu") and tm.get("wall") else 1.0
    return {"summary": s, "time": tm, "loop": loop, "cpu_scale": scale, "cpu_loop": loop * scale}


def liggghts_section(out, w):
    """The same-grains hopper in cpfd, LIGGGHTS and MPPICFoam (bench.sh's
    `liggghts/`): each code's rate against Beverloo and its CPU time;
    returns the targets-table entries (None when the step did not run)."""
    g = os.path.join(out, "liggghts")
    rep = read_json(os.path.join(g, "discharge.json"))
    if not rep:
        return None
    runs = {r["label"]: r for r in rep.get("runs", [])}
    tm = gnu_time(os.path.join(g, "cpfd", "time.txt")) or {}
    cs = read_json(os.path.join(g, "cpfd", "run", "summary.json")) or {}
    ext = {lab: read_json(os.path.join(g, lab, "run.json")) or {} for lab in ("liggghts", "mppic")}
    cpu = {"cpfd": tm.get("cpu"), **{lab: ext[lab].get("cpu_time_s") for lab in ext}}
    wall = {"cpfd": tm.get("wall"), **{lab: ext[lab].get("wall_time_s") for lab in ext}}
    steps = {"cpfd": cs.get("steps"), **{lab: ext[lab].get("steps") for lab in ext}}
    started = (read(os.path.join(g, "started"), "") or "").strip()
    w("")
    w("## The hopper against LIGGGHTS and MPPICFoam (the same grains, one core each)")
    w("")
    w(f"`cases/ci_hopper_coarse_sand.toml` to 0.55 s (started {started or 'unknown'}): the "
      "hopper of `scripts/crosscheck.sh` with the very grains a DEM run can hold "
      "(0.6–1.8 mm, ≈ 54 000 of them), in cpfd (one thread), in LIGGGHTS (DEM, "
      "Hertz–Mindlin, no coarse-graining, E 1 MPa, air left out; "
      "`scripts/run-liggghts-hopper.sh --coarse-grain 1 --youngs 1e6`) and in MPPICFoam "
      "(`scripts/run-mppic-hopper.sh`: cpfd's initial parcels on a staircase mesh). The "
      f"rate is `cpfd-compare discharge`'s fit over {rep.get('t_start')}–{rep.get('t_end')} "
      "s, against Beverloo with the conical correction at the grains' mean diameter. CPU = "
      "user + system time of the process (MPPICFoam: both of its stages).")
    w("")
    rows = []
    for lab in ("cpfd", "liggghts", "mppic"):
        r = runs.get(lab)
        if not r:
            rows.append([lab, "not run"] + [""] * 6)
            continue
        vb = r.get("vs_beverloo")
        rows.append([lab, str(r.get("particles") or "–"), fmt(r["fit"]["rate"], 4),
                     f"{vb * 100:+.1f} %" if vb is not None else "–",
                     str(steps[lab] or "–"), fmt(wall[lab]), fmt(cpu[lab])])
    w(table(["code", "grains / parcels", "rate [kg/s]", "vs Beverloo", "steps", "wall [s]",
             "CPU [s]"], rows))
    entries = []
    c, l, m = runs.get("cpfd"), runs.get("liggghts"), runs.get("mppic")
    if c and l and cpu["cpfd"] and cpu["liggghts"]:
        ratio = cpu["liggghts"] / cpu["cpfd"]
        ec, el = abs(c["vs_beverloo"]), abs(l["vs_beverloo"])
        w("")
        w(f"LIGGGHTS took {ratio:.1f}× cpfd's CPU time. Its rate is {el * 100:.0f} % from "
          f"Beverloo's, cpfd's {ec * 100:.0f} %: "
          + ("cpfd is at least as accurate, so this is the ratio at equal accuracy."
             if ec <= el else
             "cpfd is the less accurate here, so the runs are not at equal accuracy and the "
             "ratio at equal accuracy is not measured: it would need a cpfd setting whose "
             "error is no larger than LIGGGHTS' (its error against cost on the hopper: "
             "docs/accuracy-vs-cost.md)."))
        measured = f"{ratio:.1f}× at errors {ec * 100:.0f} % (cpfd) / {el * 100:.0f} % (LIGGGHTS)"
        if ec <= el:
            verdict = "met" if ratio >= TARGET_LIGGGHTS_RATIO else \
                f"missed: {TARGET_LIGGGHTS_RATIO / ratio:.1f}× short"
        else:
            verdict = ("not at equal accuracy: cpfd's rate error is "
                       f"{ec / el:.0f}× LIGGGHTS'" if el > 0 else "not at equal accuracy")
        entries.append([f"≥ {TARGET_LIGGGHTS_RATIO:.0f}× fewer core-seconds than LIGGGHTS at equal "
                        "discharge-rate accuracy (ci_hopper_coarse_sand)", measured, verdict])
    elif runs:
        entries.append([f"≥ {TARGET_LIGGGHTS_RATIO:.0f}× fewer core-seconds than LIGGGHTS at equal "
                        "discharge-rate accuracy (ci_hopper_coarse_sand)", "–",
                        "not measured (a run is missing)"])
    if c and m and cpu["cpfd"] and cpu["mppic"] and cs.get("parcel_steps") and steps["mppic"]:
        pc = cs["parcel_steps"] / cpu["cpfd"]
        pm = (m.get("particles") or 0) * steps["mppic"] / cpu["mppic"]
        if pm > 0:
            r = pc / pm
            w("")
            w(f"Per parcel-step (whole runs, start-up included): cpfd {mega(pc)} and MPPICFoam "
              f"{mega(pm)} parcel-steps per CPU-second, a ratio of {r:.1f}×. MPPICFoam's "
              "parcel-steps count its initial parcels at every step (those that have left "
              "through the orifice too), so its rate is overstated and the ratio is a lower "
              "bound.")
            entries.append([f"≥ {TARGET_MPPIC_RATIO:.0f}× MPPICFoam's parcel-steps per "
                            "core-second (ci_hopper_coarse_sand, whole run)", f"{r:.1f}×",
                            "met" if r >= TARGET_MPPIC_RATIO else
                            f"missed: {TARGET_MPPIC_RATIO / r:.1f}× short"])
    return entries


def main():
    out, report = sys.argv[1], sys.argv[2]
    m = kv(os.path.join(out, "machine.txt"))
    notices = [l for l in (read(os.path.join(out, "notices.txt"), "") or "").splitlines() if l]
    cases = []
    for line in (read(os.path.join(out, "cases.txt"), "") or "").splitlines():
        if line.strip():
            name, path = line.split(None, 1)
            cases.append((name, path))
    threads = sorted(
        {int(t[:-1]) for name, _ in cases for t in os.listdir(os.path.join(out, "cases", name))
         if t.endswith("t") and t[:-1].isdigit()}
    ) if cases else []
    crit = criterion(os.path.join(out, "criterion"))
    L = []
    w = L.append
    w("# Performance (issue 8: throughput)")
    w("")
    w("Written by `scripts/bench.sh` (do not edit by hand: run `scripts/bench.sh` to "
      "regenerate it; raw results go to `runs/bench/`). Every number below is from "
      "the run described here.")
    if m.get("quick") == "1":
        w("")
        w("**Quick mode (`--quick`): short criterion runs, small STREAM arrays and "
          "scaling — a smoke test of the script, not a measurement.**")
    w("")
    w("## Machine and run")
    w("")
    mem = int(m.get("mem_kib", "0") or 0) * 1024
    load0 = re.search(r"load average: (.*)$", m.get("uptime_start", ""))
    load1 = re.search(r"load average: (.*)$", m.get("uptime_end", ""))
    w(table(["item", "value"], [
        ["CPU", m.get("cpu", "?")],
        ["cores", m.get("cores", "?")],
        ["memory", f"{mem / 2**30:.1f} GiB"],
        ["caches", m.get("caches", "?").replace(";", "; ")],
        ["date (UTC)", m.get("date", "?")],
        ["commit", f"`{m.get('commit', '?')}` ({m.get('branch', '?')})"],
        ["baseline for the speed-up", f"`{m['baseline']}`" if "baseline" in m else "none"],
        ["compiler", m.get("rustc", "?")],
        ["kernel", m.get("kernel", "?")],
        ["`uptime` at start", f"`{m.get('uptime_start', '?')}`"],
        ["`uptime` at end", f"`{m.get('uptime_end', '?')}`"],
    ]))
    cores = int(m.get("cores", "1") or 1)
    loads = []
    for g in (load0, load1):
        if g:
            try:
                loads.append(float(g.group(1).split(",")[0]))
            except ValueError:
                pass
    w("")
    if loads and max(loads) > 0.5:
        w(f"**The machine was loaded** (1-minute load average up to {max(loads):.2f} on "
          f"{cores} cores, other jobs included): wall times are inflated where the "
          "benchmark's threads waited for a core, CPU times much less so. The "
          "numbers are to be regenerated on a quiet machine.")
    else:
        w("The machine was quiet (load average below 0.5).")
    if notices:
        w("")
        w("Notices of this run:")
        w("")
        for n in notices:
            w(f"* {n}")

    # --- memory bandwidth ------------------------------------------------
    w("")
    w("## Memory bandwidth (STREAM-like, `benches/kernels.rs`)")
    w("")
    bw = {}
    rows = []
    for (g, fn), (ns, thr) in sorted(crit.items()):
        if g != "stream":
            continue
        b = thr.get("Bytes")
        if b:
            bw[fn] = b / ns  # GB/s = B/ns
            rows.append([fn, fmt(ns / 1e6), f"{b / 2**20:.0f}", f"{b / ns:.2f}"])
    if rows:
        w("Three arrays of f64, each far larger than the last-level cache; bytes as "
          "STREAM counts them (copy 2 arrays, triad 3; write-allocate not counted).")
        w("")
        w(table(["kernel", "time [ms]", "MiB moved", "GB/s"], rows))
    else:
        w("No STREAM results (see the notices).")
    stream_bw = bw.get("triad_1t")

    # --- kernels -----------------------------------------------------------
    w("")
    w("## Kernels (`benches/kernels.rs`, criterion, mean of the samples)")
    w("")
    w("Particle kernels and the pressure solve on `cases/bench_settling.toml` after two "
      "steps; the packing solve on a synthetic sediment in the same 16 × 16 × 40 grid.")
    w("")
    rows = []
    kern = {}
    for (g, fn), (ns, thr) in sorted(crit.items()):
        if g == "stream":
            continue
        gname, _, tt = g.rpartition("_")
        n = thr.get("Elements")
        per = ns / n if n else None
        kern[(fn if gname == "particles" else gname, tt)] = (ns, n)
        unit = "parcel" if gname == "particles" else "cell"
        rows.append([f"{gname}/{fn}", tt, fmt(ns / 1e6), fmt(n) if n else "–",
                     f"{fmt(per)} ns/{unit}" if per else "–"])
    w(table(["kernel", "threads", "time [ms]", "elements", "per element"], rows) if rows
      else "No kernel results (see the notices).")
    for tt in ("1t", "2t"):
        a, b = kern.get(("deposit", tt)), kern.get(("deposit_shuffled", tt))
        if a and b:
            w("")
            w(f"Parcels in a random order instead of the fills' cell order make the deposit "
              f"{b[0] / a[0]:.2f}× slower ({tt}): what sorting by cell would recover in a "
              "flow that mixes the parcels.")

    # --- roofline ------------------------------------------------------------
    w("")
    w("## Roofline: the particle kernels against the memory bandwidth")
    w("")
    w("Bytes streamed from the parcel arrays per parcel and step, counted from the code "
      "(`scripts/bench_report.py`, `BYTES`), times the measured parcel rate, against "
      "the one-thread STREAM triad. The grid values a parcel gathers are listed but not "
      "counted: with the parcels ordered by cell they come from cache (`deposit_shuffled` "
      "above shows the cost when they are not).")
    w("")
    rows = []
    roof = {}
    for k in ("deposit", "push", "forces"):
        b = BYTES[k]
        ns_pp = None
        if (k, "1t") in kern and kern[(k, "1t")][1]:
            ns_pp = kern[(k, "1t")][0] / kern[(k, "1t")][1]
        achieved = b["stream"] / ns_pp if ns_pp else None
        frac = achieved / stream_bw if achieved and stream_bw else None
        floor_ns = b["stream"] / stream_bw if stream_bw else None
        roof[k] = frac
        rows.append([k, b["stream"], fmt(ns_pp), fmt(floor_ns), fmt(achieved),
                     f"{frac:.2f}" if frac else "–"])
    w(table(["kernel", "B/parcel-step", "measured ns/parcel (1 thread)",
             "ns at STREAM triad", "achieved GB/s", "fraction of STREAM"], rows))
    w("")
    for k in ("deposit", "push", "forces"):
        w(f"* **{k}**: {BYTES[k]['what']}. Grid: {BYTES[k]['grid']}.")

    # --- whole cases ---------------------------------------------------------
    w("")
    w("## Whole cases (`cpfd run`)")
    w("")
    w("Per core = divided by the rayon threads. CPU = user + system time of the "
      "process. Peak memory is the maximum resident set (`/usr/bin/time -v`); "
      "'estimate' is `cpfd check`'s count of the arrays.")
    w("")
    rows = []
    stage_rows = []
    stages = ["mapping", "packing", "forces", "fluid", "pressure", "push", "monitors", "output"]
    cpfd1 = {}
    for name, _ in cases:
        chk = check_info(os.path.join(out, f"check-{name}.txt"))
        for t in threads:
            r = cpfd_case(os.path.join(out, "cases", name, f"{t}t"))
            if not r:
                rows.append([name, t] + ["failed"] + [""] * 10)
                continue
            s, tm = r["summary"], r["time"]
            if t == 1:
                cpfd1[name] = r
            wall = s["wall_time"]
            ps = s["parcel_steps"]
            cells = chk.get("cells") or 0
            rss = tm.get("rss")
            parcels = chk.get("parcels") or s["parcels_present"]
            rows.append([
                name, t, fmt(parcels), fmt(cells), fmt(s["steps"]), fmt(wall),
                fmt(tm.get("cpu")), mega(ps / wall), mega(ps / (wall * t)),
                mega(ps / tm["cpu"]) if tm.get("cpu") else "–",
                mega(cells * s["steps"] / wall),
                fmt(wall / s["simulated_time"]) if s["simulated_time"] > 0 else "–",
                f"{rss / 2**20:.1f}" if rss else "–",
                f"{rss / parcels:.0f}" if rss and parcels else "–",
                f"{chk.get('est_pp', '–')} / {chk.get('est_pc', '–')}",
            ])
            tot = sum(s["stage_seconds"].values())
            stage_rows.append([name, t] + [f"{100 * s['stage_seconds'][k] / tot:.1f}" for k in stages]
                              + [fmt(tot)])
    w(table(["case", "threads", "parcels", "cells", "steps", "wall [s]", "CPU [s]",
             "parcel-steps/s", "per core", "per CPU-s", "cell-steps/s",
             "wall per simulated s", "peak RSS [MiB]", "RSS B/parcel",
             "estimate B/parcel / B/cell"], rows))
    w("")
    w("Share of the time in each stage (`summary.json` `stage_seconds`, %):")
    w("")
    w(table(["case", "threads"] + stages + ["Σ stages [s]"], stage_rows))

    # --- speed-up against the baseline --------------------------------------
    if "baseline" in m:
        w("")
        w(f"## Speed-up against the baseline `{m['baseline'][:12]}`")
        w("")
        w("The same cases with one thread, built from the baseline revision in the same run. "
          "Each baseline run is followed at once by a run of the current build ('now'), "
          "and the speed-up compares that adjacent pair; 'now, earlier run' is the current "
          "build's one-thread run of the table above, a measure of the timing noise.")
        w("")
        rows = []
        for name, _ in cases:
            b = cpfd_case(os.path.join(out, "baseline", name))
            c = cpfd_case(os.path.join(out, "paired", name)) or cpfd1.get(name)
            e = cpfd1.get(name)
            if not b or not c:
                rows.append([name] + ["–"] * 7)
                continue
            bs, cs = b["summary"], c["summary"]
            same = "yes" if bs["steps"] == cs["steps"] and bs["solids_mass_present"] == cs["solids_mass_present"] else "no"
            bc, cc = b["time"].get("cpu"), c["time"].get("cpu")
            ec = e["time"].get("cpu") if e else None
            rows.append([name, fmt(bs["wall_time"]), fmt(cs["wall_time"]),
                         f"{bs['wall_time'] / cs['wall_time']:.2f}",
                         f"{bc / cc:.2f}" if bc and cc else "–",
                         f"{b['cpu_loop'] / c['cpu_loop']:.2f}",
                         fmt(ec) if ec else "–", same])
        w(table(["case", "baseline wall [s]", "now wall [s]", "speed-up (wall)",
                 "speed-up (CPU)", "speed-up (time loop, CPU)", "now, earlier run: CPU [s]",
                 "same steps and solids mass"], rows))
        w("")
        w("On a loaded machine the two runs met different loads: the CPU columns are the "
          "comparable ones.")

    # --- MPPICFoam -----------------------------------------------------------
    w("")
    w("## The same setups in MPPICFoam (OpenFOAM v1912, one core)")
    w("")
    w("`scripts/run-mppic-settling.sh` on each case: cpfd's own initial parcels, the "
      "same cells and end time, fixed Δt = the case's `max_dt` (cpfd chooses Δt ≤ max_dt "
      "from its CFL limits, so the step counts may differ: the comparison is per "
      "parcel-step). 'Run' is the CPU time of the whole process (start-up and output "
      "included). 'Time loop' excludes them: for MPPICFoam the `ExecutionTime` (CPU) "
      "between its first and last step, for cpfd the sum of the stage timers without "
      "output times the process's CPU/wall ratio (the timers are wall clock). A case "
      "with solids (the hopper) runs by `scripts/run-mppic-hopper.sh` instead: its "
      "staircase mesh keeps the cells outside the solids (so fewer cells than cpfd's "
      "box) and the parcels in them, in two stages around the gate (both stages' "
      "processes in 'run', each stage's first-to-last step in 'time loop'); its "
      "parcel-steps count the initial parcels at every step, those that have left "
      "through the orifice too, so its rate is overstated and the ratio is a lower "
      "bound.")
    w("")
    rows = []
    ratios = {}
    for name, _ in cases:
        rj = read_json(os.path.join(out, "mppic", name, "run.json"))
        c = cpfd1.get(name)
        if not rj or rj.get("exit_code") != 0:
            rows.append([name] + ["not run"] + [""] * 8)
            continue
        np_, steps = rj["parcels"], rj["steps"]
        lcpu, lsteps = mppic_run_loop(os.path.join(out, "mppic", name))
        m_run = np_ * steps / rj["cpu_time_s"] if rj["cpu_time_s"] else None
        m_loop = np_ * lsteps / lcpu if lcpu else None
        c_run = c_loop = None
        if c:
            cs = c["summary"]
            c_run = cs["parcel_steps"] / c["time"]["cpu"] if c["time"].get("cpu") else None
            c_loop = cs["parcel_steps"] / c["cpu_loop"] if c["cpu_loop"] else None
        r_run = c_run / m_run if c_run and m_run else None
        r_loop = c_loop / m_loop if c_loop and m_loop else None
        ratios[name] = (r_loop, r_run)
        rows.append([name, fmt(np_), fmt(rj["cells"]), fmt(steps),
                     fmt(rj["wall_time_s"]), fmt(rj["cpu_time_s"]),
                     mega(m_run), mega(m_loop), mega(c_run), mega(c_loop),
                     f"{r_run:.1f}" if r_run else "–", f"{r_loop:.1f}" if r_loop else "–"])
    w(table(["case", "parcels", "cells", "MPPICFoam steps", "MPPICFoam wall [s]",
             "MPPICFoam CPU [s]", "MPPICFoam parcel-steps per CPU-s (run)",
             "(time loop)", "cpfd 1 thread (run)", "(time loop)", "ratio (run)",
             "ratio (time loop)"], rows))

    # --- LIGGGHTS ----------------------------------------------------------------
    lig = liggghts_section(out, w)

    # --- scaling ---------------------------------------------------------------
    w("")
    w("## Scaling (one thread, generated columns, 64 parcels per cell)")
    w("")
    srows = []
    pts = []
    sdir = os.path.join(out, "scaling")
    names = sorted((d for d in os.listdir(sdir) if os.path.isdir(os.path.join(sdir, d))),
                   key=lambda d: float(d)) if os.path.isdir(sdir) else []
    big = None
    for n in names:
        r = cpfd_case(os.path.join(sdir, n))
        chk = check_info(os.path.join(sdir, f"check-{n}.txt"))
        if not r:
            srows.append([n, "failed"] + [""] * 8)
            continue
        s, tm = r["summary"], r["time"]
        p = chk.get("parcels") or s["parcels_present"]
        per_step = r["cpu_loop"] / s["steps"]
        no_p = (r["loop"] - s["stage_seconds"]["pressure"]) * r["cpu_scale"] / s["steps"]
        setup = s["wall_time"] - sum(s["stage_seconds"].values())
        rss = tm.get("rss")
        pts.append((p, rss, per_step))
        if big is None or p > big[0]:
            big, big_name = (p, r), n
        srows.append([n, fmt(p), fmt(chk.get("cells")), fmt(s["steps"]), fmt(setup),
                      f"{r['cpu_scale']:.2f}", fmt(per_step), fmt(1e9 * per_step / p),
                      fmt(1e9 * no_p / p), f"{s['pressure_iterations_total'] / s['steps']:.0f}",
                      f"{rss / 2**20:.0f}" if rss else "–", f"{rss / p:.0f}" if rss else "–",
                      f"{chk.get('est_mib', '–')}"])
    w("Time per step: the stage timers without output, times the process's CPU/wall "
      "ratio (shown). The pressure CG is preconditioned by one aggregation-multigrid "
      "V-cycle (src/fluid/multigrid.rs); the CG-iterations column shows how its "
      "iterations grow with the grid, and the column without the pressure solve the "
      "parcel work alone.")
    w("")
    w(table(["target", "parcels", "cells", "steps", "setup [s]", "CPU/wall",
             "CPU per step [s]", "ns per parcel-step", "without the pressure solve",
             "CG iterations per step", "peak RSS [MiB]", "RSS B/parcel", "estimate [MiB]"], srows))
    slope = None
    if len([q for q in pts if q[1]]) >= 2:
        xs = [q[0] for q in pts if q[1]]
        ys = [q[1] for q in pts if q[1]]
        mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
        sxx = sum((x - mx) ** 2 for x in xs)
        slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
        icpt = my - slope * mx
        ts = [q[2] for q in pts]
        tslope = sum((x - mx) * (t - sum(ts) / len(ts)) for x, t in zip(xs, ts)) / sxx
        dev_m = max(abs(y - (icpt + slope * x)) / y for x, y in zip(xs, ys))
        per = [1e9 * t / x for x, t in zip(xs, ts)]
        w("")
        w(f"Least-squares line through the peak memory: **{slope:.0f} B per parcel** "
          f"(its share of the cell arrays at 64 parcels per cell included) "
          f"{icpt / 2**20:+.1f} MiB, largest deviation from the line {100 * dev_m:.1f} %. "
          f"Time per step: slope {1e9 * tslope:.0f} ns per parcel; per parcel-step from "
          f"{min(per):.0f} to {max(per):.0f} ns over the sizes.")
    if big:
        p, r = big
        s = r["summary"]
        st = {k: v * r["cpu_scale"] for k, v in s["stage_seconds"].items()}
        w("")
        chk = check_info(os.path.join(sdir, f"check-{big_name}.txt"))
        l3 = re.search(r"L3 cache ([^;]*)", m.get("caches", ""))
        arrays = f"{p * chk['est_pp'] / 2**20:.0f} MiB of parcel arrays" if chk.get("est_pp") else "parcel arrays"
        w(f"Largest run ({fmt(p)} parcels, {arrays}; last-level cache "
          f"{l3.group(1).strip() if l3 else '?'}): the stages per parcel-step (CPU-scaled "
          "as above) and the bandwidth the streamed bytes imply:")
        w("")
        rows = []
        for k, key in (("mapping", "deposit"), ("forces", "forces"), ("push", "push")):
            # map_to_grid also runs once in Simulation::new.
            calls = s["steps"] + (1 if k == "mapping" else 0)
            ns = 1e9 * st[k] / (calls * p)
            gbs = BYTES[key]["stream"] / ns
            rows.append([k, fmt(ns), BYTES[key]["stream"], fmt(gbs),
                         f"{gbs / stream_bw:.2f}" if stream_bw else "–"])
            roof[key + "_big"] = gbs / stream_bw if stream_bw else None
        w(table(["stage", "ns/parcel-step", "B/parcel-step", "GB/s", "fraction of STREAM triad"], rows))

    # --- targets -----------------------------------------------------------------
    w("")
    w("## The issue's targets against this run")
    w("")
    rows = []
    for name, (r_loop, r_run) in ratios.items():
        v = r_loop or r_run
        rows.append([f"≥ {TARGET_MPPIC_RATIO:.0f}× MPPICFoam's parcel-steps per core-second ({name}, time loop)",
                     f"{v:.1f}×" if v else "–",
                     ("met" if v >= TARGET_MPPIC_RATIO else f"missed: {TARGET_MPPIC_RATIO / v:.1f}× short") if v else "–"])
    for k in ("deposit", "push"):
        for tag, lab in ((k, "bench_settling, criterion"), (k + "_big", "largest scaling run")):
            f = roof.get(tag)
            if f is None:
                continue
            rows.append([f"{k} kernel ≥ 1/3 of STREAM triad ({lab})", f"{f:.2f}",
                         "met" if f >= TARGET_BW_FRACTION else f"missed: {TARGET_BW_FRACTION / f:.1f}× short"])
    for name, _ in cases:
        chk = check_info(os.path.join(out, f"check-{name}.txt"))
        if chk.get("est_pp"):
            v = chk["est_pp"]
            rows.append([f"≤ {TARGET_BYTES_PER_PARCEL:.0f} B per parcel ({name}, estimate)", f"{v} B",
                         "met" if v <= TARGET_BYTES_PER_PARCEL else f"missed by {v - TARGET_BYTES_PER_PARCEL:.0f} B"])
    if slope:
        rows.append([f"≤ {TARGET_BYTES_PER_PARCEL:.0f} B per parcel (scaling, measured peak RSS slope)",
                     f"{slope:.0f} B",
                     "met" if slope <= TARGET_BYTES_PER_PARCEL else f"missed by {slope - TARGET_BYTES_PER_PARCEL:.0f} B"])
    rows.extend(lig or [])
    w(table(["target", "measured", "verdict"], rows))
    w("")
    notes = read(os.path.join(os.path.dirname(os.path.abspath(__file__)), "bench_notes.md"))
    if notes:
        w(notes.rstrip())
    with open(report, "w") as f:
        f.write("\n".join(L) + "\n")


if __name__ == "__main__":
    main()
