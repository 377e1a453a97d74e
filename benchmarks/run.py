"""icpio's benchmarks in one command: accuracy against the paper and against mrcal, and speed.

    python benchmarks/run.py            # the full run; writes benchmarks/RESULTS.md
    python benchmarks/run.py --quick    # a few rows and runs of each part (a smoke test, < ~20 s)
    python benchmarks/run.py --out X.md --json X.json --parts 1,3

Part 1: the paper's cameras (tests/paper.py), PH -> CV into OpenCV targets of 5, 8, 12 and 14
coefficients and CV -> PH, by the closed-form formulas, the paper's linear method and refine.
Part 2: CV -> CV conversions by mrcal-convert-lensmodel (when installed) and by icpio, lsq and max.
Part 3: in-process and command-line speed, and ``icpio batch`` throughput.
Every residual is measured by the same code on the same dense validation grid.
The machine's environment (OpenBLAS and the rest) is used as it is.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import accuracy  # noqa: E402
import regularize  # noqa: E402
import speed  # noqa: E402
import startup  # noqa: E402
import timing  # noqa: E402
import vs_mrcal  # noqa: E402

COMMAND = "python benchmarks/run.py"


def px(v):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if v == 0:
        return "0"
    if abs(v) < 1e-3:
        return f"{v:.1e}"
    if abs(v) >= 1000:
        return f"{v:.4g}"
    return f"{v:.4f}" if abs(v) < 10 else f"{v:.2f}"


def ms(s):
    if s is None:
        return "–"
    return f"{s * 1e3:.3g} ms" if s < 1 else f"{s:.3g} s"


def cores_note(m):
    aff = m.get("affinity")
    return "" if aff in (None, m["nproc"]) else f", {aff} usable by this process"


def ok(flag):
    return "met" if flag else "**missed**"


def table(head, rows):
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


# --- the report ------------------------------------------------------------------------------

def render(res, quick):
    m = res["machine"]
    L = [f"# icpio benchmarks{' (quick run: a smoke test, not the results)' if quick else ''}", "",
         f"Written by `{COMMAND}{' --quick' if quick else ''}` on {m['date']} "
         f"in {res['elapsed_s']:.0f} s. Re-run that command to refresh this file.", "",
         "## Machine", "",
         table(["", ""], [
             ("CPU", f"{m['cpu']} ({m['nproc']} cores{cores_note(m)})"),
             ("OS", m["os"]),
             ("Python", m["python"]), ("numpy", f"{m['numpy']} ({m['blas']})"),
             ("scipy", m["scipy"]), ("BLAS environment", m["blas_env"]),
             ("pycolmap", m["pycolmap"]), ("OpenCV", m["opencv"]),
             ("mrcal", m["mrcal"] or "not installed"), ("hyperfine", m["hyperfine"] or "not installed"),
             ("icpio", f"{m['icpio']} (commit {res.get('commit') or '?'})"),
             ("load average (1 min) at start / end", " / ".join(
                 f"{v:.2f}" for v in (res.get("load_start") or [0])[:1] + (res.get("load_end") or [0])[:1])),
         ]), "",
         "The machine is shared with other engineers' test runs, so wall times carry noise: each "
         "command table gives the median, the fastest run and the CPU time (user + system; hyperfine 1.15 gives its mean).",
         ""]
    L += render_summary(res)
    if "part1" in res:
        L += render_part1(res["part1"])
    if "part2" in res:
        L += render_part2(res["part2"])
    if "part3" in res:
        L += render_part3(res["part3"])
    if "startup" in res:
        L += startup.render(res["startup"])
    if res.get("startup_counts"):
        L += startup.render_counts(res["startup_counts"])
    if "part4" in res:
        L += regularize.render(res["part4"])
    return "\n".join(L) + "\n"


def targets_summary(res):
    """[(target, measured, met, why)] for every target of the issue that this run measured."""
    out = []
    p3 = res.get("part3")
    if p3:
        for row in p3["in_process"]:
            if not row["target_s"]:
                continue
            met = row["median_s"] <= row["target_s"]
            out.append((f"{row['label']} in-process < {ms(row['target_s'])}", ms(row["median_s"]),
                        met, "" if met else profile_cause(p3, row["label"])))
        warm = {r["label"]: r for r in p3.get("warm", [])}
        for row in p3["cli"]:
            if row.get("target_s") and "wall" in row:
                met = row["wall"]["median"] <= row["target_s"]
                why = ""
                if not met:
                    w = warm.get(row["label"]) or (warm.get(next(iter(warm), None))
                                                   if row["key"] == "cli_exact_cached" else None)
                    if w:
                        why = (f"the command's own work is {ms(w['median_s'])} (warm process); "
                               f"the other {ms(row['wall']['median'] - w['median_s'])} are "
                               "interpreter start-up and imports. ")
                    why += profile_cause(p3, row["label"])
                out.append((f"{row['label']} < {ms(row['target_s'])}", ms(row["wall"]["median"]),
                            met, why))
        b = p3.get("batch", {})
        if "files_per_s" in b:
            met = b["files_per_s"] >= b["target"]
            out.append((f"icpio batch > {b['target']} files/s (exact, {b['jobs']} jobs)",
                        f"{b['files_per_s']:.0f} files/s", met,
                        "" if met or "profile" not in b else
                        f"{b['profile_label']}: " + describe_profile(b["profile"])))
    p2 = res.get("part2")
    if p2 and "rows" in p2:
        for row in p2["rows"]:
            name = f"{row['source']} {row['from']} -> {row['to']}"
            lsq, mx, mr = row["lsq"], row["max"], row["mrcal"]
            out.append((f"refine RMS <= mrcal's: {name}", f"{px(lsq['rms'])} vs {px(mr['rms'])} px",
                        lsq["rms"] <= mr["rms"], ""))
            out.append((f"max objective: max <= half mrcal's: {name}",
                        f"{px(mx['max'])} vs {px(mr['max'])} px (rms {px(mx['rms'])})",
                        mx["max"] <= 0.5 * mr["max"], bound_cause(mx, mr)))
    ratios = []
    for row in res.get("part1", []):
        if "scipy" in row:
            ratios.append((row["scipy"]["ratio"], f"{row['camera']} {row['direction']} {row['target']}"))
    for row in (p2 or {}).get("rows", []):
        ratios.append((row["lsq"]["scipy"]["ratio"], f"{row['source']} {row['from']} -> {row['to']}"))
    if ratios:
        worst = max(ratios)
        out.append(("refine within 1 % of scipy least_squares (fit-point RMS), every refine row",
                    f"worst ratio {worst[0]:.5f} ({worst[1]}; {len(ratios)} rows)",
                    worst[0] <= 1.01, ""))
    return out


def _short(where):
    """'icpio/convert.py:278(_report)' -> 'convert._report'."""
    import re

    m = re.match(r"(?:icpio/|readers/|writers/)?(?:models/)?([\w]+)\.py:\d+\((.+)\)$", where)
    return f"{m.group(1)}.{m.group(2)}" if m else where


def describe_profile(prof, floor=None):
    """One line: the top functions by own time, the heavy calls by cumulative time, and for a
    command the imports."""
    parts = ["own time: " + ", ".join(f"`{_short(w)}` {100 * s:.0f} %"
                                      for w, s, _ in prof["own"][:3])]
    heavy = [(w, s) for w, s in prof["cumulative"] if s < 0.9][:4]
    if heavy:
        parts.append("cumulative: " + ", ".join(f"`{_short(w)}` {100 * s:.0f} %" for w, s in heavy))
    imp = prof.get("imports")
    if imp:
        top = ", ".join(f"{n} {ms(t)}" for n, t in imp["by_package"][:5])
        parts.append(f"imports {ms(imp['total_s'])} ({top})")
    if floor:
        parts.append(floor)
    return "; ".join(parts)


def profile_cause(p3, label):
    prof = p3["profiles"].get(label)
    if not prof:
        return ""
    floor = None
    if prof.get("imports"):
        f = p3["floor"].get("python -c 'import numpy'")
        if f:
            floor = (f"`python -c 'import numpy'` alone: {ms(f['median'])} median, "
                     f"{ms(f['min'])} fastest")
    return describe_profile(prof, floor)


def bound_cause(mx, mr):
    if "bound" not in mx:
        return ""
    return (f"not reachable: no model of this target gets its maximum below {px(mx['bound'])} px "
            f"on a subset of the grid (p-norm bound, p = 512), above half of mrcal's "
            f"{px(0.5 * mr['max'])} px; icpio's max is {100 * (mx['max'] / mx['bound'] - 1):.0f} % "
            f"above that bound")


def render_summary(res):
    rows = targets_summary(res)
    if not rows:
        return []
    L = ["## Targets", "",
         "The issue's targets (2 cores). Where one is missed, the cause is in the last column "
         "(the top functions by own time, from cProfile; details under *Where the time goes*).", "",
         table(["target", "measured", "", "cause where missed"],
               [(t, v, ok(m), why) for t, v, m, why in rows]), ""]
    return L


def render_part1(rows):
    L = ["## 1. Accuracy on the paper's cameras", "",
         "Sony A6000 and GoPro Hero 4 as typed from Lin, Tseng & Chiang (Sensors 2022) Tables 2-4 "
         "(tests/paper.py). PH -> CV into OpenCV targets of 5 (fx fy cx cy k1 k2 p1 p2 k3), 8 (+ "
         "k4 k5 k6, the rational denominator), 12 (+ s1..s4) and 14 (+ tau_x tau_y) coefficients; "
         "CV -> PH into the full PH target (c xp yp K1 K2 K3 P1 P2 B1 B2) with the paper's pixel "
         "size. Methods: `closed-form` (the rescaling formulas the paper compares against, "
         "Tables 7/8: k_i = K_i c^2i, p1 = -P2 c, p2 = P1 c; only k1 k2 k3 p1 p2 are set, so "
         "its rows are the same for every target), `paper` (the linear solution, Section 3) and "
         "`refine` (icpio's default: the linear start, then every free parameter by nonlinear "
         "least squares).", "",
         f"Residuals: the validation grid of the Report, {accuracy.VALIDATION_GRID[0]} x "
         f"{accuracy.VALIDATION_GRID[1]} points spanning the whole image edge to edge (denser than "
         f"and offset from the {accuracy.sampling.FIT_GRID[0]} x {accuracy.sampling.FIT_GRID[1]} "
         "fit grid), unprojected by the source and projected by the result; |difference| in px. "
         "`scipy` is scipy.optimize.least_squares (lm, and trf with 3-point Jacobians; the "
         "better one) run to 1e-15 tolerances on the same problem from the same linear start "
         "over the same fit points; `ratio` is refine's fit-point RMS over scipy's (<= 1.01 is "
         "the target). `reported max` is the Report's maximum (the grid's, refined by a local "
         "search from its worst points); `dense max` is the largest residual on a "
         f"{accuracy.DENSE_GRID[0]} x {accuracy.DENSE_GRID[1]} grid (4 x denser per direction), "
         "computed here independently of the Report.", ""]
    body = []
    notes = []
    for r in rows:
        if "error" in r:
            body.append((r["camera"], r["direction"], r["target"], r["method"], "–", "–", "–", "–",
                         "–", f"not converted: {r['error']}"))
            continue
        sc = r.get("scipy")
        note = "; ".join(dict.fromkeys(r.get("notes", [])))
        if r.get("coverage", 1) < 1:
            note = (note + "; " if note else "") + \
                f"validated on the {100 * r['coverage']:.1f} % of the grid where the source inverts"
        if not r.get("report_check", True):
            note += " REPORT DIFFERS FROM AN INDEPENDENT EVALUATION"
        body.append((r["camera"], r["direction"], r["target"], r["method"], px(r["rms"]),
                     px(r["p95"]), px(r["max"]), px(r["dense_max"]) if "dense_max" in r else "–",
                     f"{px(sc['scipy_fit_rms'])} / {sc['ratio']:.4f}" if sc else "",
                     note))
    L.append(table(["camera", "direction", "target", "method", "RMS px", "p95 px",
                    "reported max px", "dense max px", "scipy fit RMS / ratio", "notes"], body))
    L += ["", "Every row's RMS and max were also recomputed independently of the Report from the "
          "two models; they agree to 1e-9 relative unless a row says otherwise. A GoPro PH model "
          "maps to OpenCV models that fold (stop being invertible) near the corners, and the GoPro "
          "CV model folds itself: those rows were converted with `allow_fold=True` / "
          "`valid_region=True` as their notes say, never silently.", ""]
    return L


def render_part2(p2):
    L = ["## 2. Against mrcal", ""]
    if "skipped" in p2:
        return L + [f"Skipped: {p2['skipped']}.", ""]
    L += [f"mrcal: `{p2['mrcal_cmd']}` (Debian's mrcal, run as its own process under "
          "/usr/bin/python3; default 30 x 20 fit grid, random seed near zero, one trial). "
          "The input .cameramodel is written and the output read by mrcal's own "
          "`mrcal.cameramodel`; mrcal's OPENCVn intrinsics are read as fx fy cx cy k1 k2 p1 p2 k3 "
          "k4 k5 k6 s1 s2 s3 s4 (OpenCV's order), and that reading is checked on every run: "
          "`mrcal.project` and icpio's model built from the intrinsics agree on 200 random rays "
          "to the `order check` column (px), for the input and for mrcal's output.", "",
          "icpio: `convert(..., objective=\"lsq\")` (refine) and `objective=\"max\"` (minimax by "
          "IRLS). All models are evaluated by icpio's residual code on the same "
          f"{accuracy.VALIDATION_GRID[0]} x {accuracy.VALIDATION_GRID[1]} grid over the whole "
          "image. `mrcal printed` is the RMS mrcal itself prints (over its own fit grid). "
          f"`dense max`: the largest residual on a {accuracy.DENSE_GRID[0]} x "
          f"{accuracy.DENSE_GRID[1]} grid (4 x denser per direction); `reported max`: icpio's "
          "Report (the grid's maximum refined by a local search).", ""]
    head = ["source", "to", "order check px", "mrcal RMS / p95 / max", "mrcal printed",
            "icpio lsq RMS / p95 / max", "scipy ratio", "icpio max RMS / p95 / max",
            "max vs mrcal's", "dense max mrcal / lsq / max", "reported max lsq / max"]
    body = []
    for r in p2["rows"]:
        mr, lsq, mx = r["mrcal"], r["lsq"], r["max"]
        body.append((r["source"], f"{r['from']} -> {r['to']}",
                     f"{max(r['order_check_px'], mr['order_check_px']):.1e}",
                     f"{px(mr['rms'])} / {px(mr['p95'])} / {px(mr['max'])}", px(mr["printed_rms"]),
                     f"{px(lsq['rms'])} / {px(lsq['p95'])} / {px(lsq['max'])}",
                     f"{lsq['scipy']['ratio']:.4f}",
                     f"{px(mx['rms'])} / {px(mx['p95'])} / {px(mx['max'])}",
                     f"{mx['max'] / mr['max']:.2f} x" if mr["max"] > 0 else "–",
                     " / ".join(px(d.get("dense_max", float("nan"))) for d in (mr, lsq, mx)),
                     " / ".join(px(d.get("reported_max", d["max"])) for d in (lsq, mx))))
    L += [table(head, body), ""]
    L += ["Wall time of each command (median of repeated runs; hyperfine when installed). "
          f"icpio end to end: `icpio convert IN OUT --to FMT --model N [--objective max]` on "
          f"{p2['cli_format']}; the CLI's output file was read back and evaluated as well "
          "(`CLI = library` says its residual equals the library's).", ""]
    head = ["source", "to", "mrcal median / fastest / CPU", "icpio lsq median / fastest / CPU",
            "icpio max median / fastest / CPU", "in process lsq / max", "CLI = library"]
    body = []
    for r in p2["rows"]:
        cells = []
        same = True
        for k in ("mrcal", "lsq", "max"):
            w = r[k].get("wall")
            cells.append(f"{ms(w['median'])} / {ms(w['min'])} / {ms(w['cpu'])}" if w else
                         r[k].get("cli_error", "–"))
            if k != "mrcal":
                same &= ("cli_rms" in r[k] and abs(r[k]["cli_rms"] - r[k]["rms"]) <= 1e-6 * max(
                    1, r[k]["rms"]) and abs(r[k]["cli_max"] - r[k]["max"]) <= 1e-6 * max(1, r[k]["max"]))
        inproc = f"{ms(r['lsq']['in_process_s'])} / {ms(r['max']['in_process_s'])}"
        body.append((r["source"], f"{r['from']} -> {r['to']}", *cells, inproc,
                     "yes" if same else "**no**"))
    L += [table(head, body), ""]
    return L


def render_part3(p3):
    waited = ""
    if p3.get("load_at_start") is not None:
        waited = (f"Part 3 waited {p3['waited_s']:.0f} s for a quiet machine and started at a "
                  f"1-minute load average of {p3['load_at_start']:.2f}")
        o = p3.get("others")
        if o:
            busy = ", ".join(f"{n} {c:.2f}" for n, c in o["busiest"])
            waited += (f"; other processes were using {o['cores']:.2f} of the "
                       f"{os.cpu_count()} cores then" + (f" ({busy})" if busy else ""))
        waited += ". "
    L = ["## 3. Speed", "", waited + "In process (`time.perf_counter`, median of many runs after a warm-up "
         "call; the Report's dense validation is part of every conversion):", ""]
    L.append(table(["case", "median", "fastest", "runs", "target", ""],
                   [(r["label"], ms(r["median_s"]), ms(r.get("min_s")), r["runs"],
                     f"< {ms(r['target_s'])}" if r["target_s"] else "(none)",
                     ok(r["median_s"] <= r["target_s"]) if r["target_s"] else "")
                    for r in p3["in_process"]]))
    L += ["", f"Commands end to end (`{p3['icpio_exe']}`, the console script beside the "
          f"interpreter; {p3['cli_format']}):", ""]
    body = []
    for name, w in p3["floor"].items():
        body.append((f"`{name}` (the floor)", ms(w["median"]), ms(w["min"]), ms(w["cpu"]),
                     w["runs"], w["how"], "", "", ""))
    for r in p3["cli"]:
        if "error" in r:
            body.append((r["label"], "–", "–", "–", "–", "–", "", r["error"], ""))
            continue
        w = r["wall"]
        t = r.get("target_s")
        body.append((r["label"], ms(w["median"]), ms(w["min"]), ms(w["cpu"]), w["runs"], w["how"],
                     f"< {ms(t)}" if t else "", ok(w["median"] <= t) if t else "",
                     f"{w['load']:.2f}" if w.get("load") is not None else ""))
    L.append(table(["command", "median", "fastest", "CPU", "runs", "how", "target", "",
                    "load after"], body))
    if any(r.get("key") == "cli_exact_cached" for r in p3["cli"]):
        L += ["", "This machine sets `PYTHONDONTWRITEBYTECODE=1` and icpio is an editable install, "
              "so every `icpio` run compiles icpio's sources again (`builtins.compile` in the "
              "profiles below); the row *with a bytecode cache* (the variable unset, the cache in a "
              "temporary `PYTHONPYCACHEPREFIX`) is what an ordinary install sees."]
    if p3.get("warm"):
        L += ["", "The same `icpio convert` commands run by `icpio.cli.main(argv)` inside one warm "
              "process (every import already done), so what is left is the command's own work: "
              "reading, converting, the Report, the atomic write:", ""]
        L.append(table(["command", "median", "fastest", "runs"],
                       [(r["label"], ms(r["median_s"]), ms(r["min_s"]), r["runs"])
                        for r in p3["warm"]]))
    b = p3.get("batch", {})
    L += ["", "`icpio batch`:", ""]
    if "skipped" in b:
        L.append(f"Skipped: {b['skipped']}.")
    elif "error" in b:
        L.append(f"Failed: {b['error']}")
    else:
        L.append(f"{b['files']} generated OpenCV-5 files (the Sony CV model, fx varied per file), "
                 f"exact conversions, `{b['cmd']}`: median {b['seconds']:.2f} s of "
                 f"{len(b['runs'])} run(s), **{b['files_per_s']:.0f} files/s** "
                 f"(target > {b['target']}: {ok(b['files_per_s'] >= b['target'])}); "
                 f"{b['written']} output files written.")
    profiles = dict(p3["profiles"])
    if "profile" in b:
        profiles[b["profile_label"]] = b["profile"]
    if profiles:
        L += ["", "### Where the time goes", "",
              "cProfile of each case that missed its target, and of the minimax refit, which "
              "has none (own time: the function's own code; cumulative: it and all it calls; "
              "shares of the profiled total).", ""]
        for label, prof in profiles.items():
            L += [f"**{label}** (profiled total {ms(prof['total_s'])}):", ""]
            L.append(table(["function", "own", "cumulative"],
                           [(f"`{w}`", f"{100 * s:.1f} %", f"{100 * c:.1f} %")
                            for w, s, c in prof["own"]]))
            L += ["", "Cumulative, icpio's own functions: " + "; ".join(
                f"`{w}` {100 * s:.0f} %" for w, s in prof["cumulative"][:8]), ""]
            imp = prof.get("imports")
            if imp:
                L += [f"Imports (`python -X importtime`, self time summed by top-level package; "
                      f"{ms(imp['total_s'])} in all): " + "; ".join(
                          f"{name} {ms(t)}" for name, t in imp["by_package"]), ""]
    return L + [""]


def commit():
    """HEAD's short hash, and whether the code measured differs from it (uncommitted changes
    in the package, the plugins or the benchmarks)."""
    import subprocess

    root = str(HERE.parent)
    r = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        return None
    head = r.stdout.strip()
    d = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no", "--",
                        "icpio", "readers", "writers", "benchmarks/*.py"],
                       capture_output=True, text=True)
    dirty = sorted({line[3:].split("/")[0] for line in d.stdout.splitlines() if line.strip()})
    return head + (f", with uncommitted changes in {', '.join(dirty)}" if dirty else "")


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items() if k != "scipy_model"}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if hasattr(o, "item"):
        return o.item()
    return o


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="a few rows and runs of each part (smoke test)")
    ap.add_argument("--out", default=None,
                    help="where to write the Markdown report (default: benchmarks/RESULTS.md; "
                         "with --quick: print it instead unless --out is given)")
    ap.add_argument("--json", default=None, help="also write the raw numbers as JSON")
    ap.add_argument("--parts", default="1,2,3,4", help="which parts to run (default 1,2,3,4)")
    args = ap.parse_args(argv)
    parts = {p.strip() for p in args.parts.split(",") if p.strip()}
    t0 = time.perf_counter()
    res = {"machine": timing.machine_info(), "commit": commit(), "quick": args.quick,
           "load_start": timing.load_average()}
    if "1" in parts:
        print("part 1: accuracy on the paper's cameras ...", file=sys.stderr, flush=True)
        res["part1"] = accuracy.part1(quick=args.quick)
    if "2" in parts:
        print("part 2: against mrcal ...", file=sys.stderr, flush=True)
        res["part2"] = vs_mrcal.part2(quick=args.quick)
    if "3" in parts:
        print("part 3: speed ...", file=sys.stderr, flush=True)
        res["part3"] = speed.part3(quick=args.quick)
        res["startup"] = startup.measure(quick=args.quick)
        if not args.quick:
            res["startup_counts"] = startup.count()
    if "4" in parts:
        print("part 4: regularized fits ...", file=sys.stderr, flush=True)
        res["part4"] = regularize.regularization(quick=args.quick)
    res["load_end"] = timing.load_average()
    res["elapsed_s"] = time.perf_counter() - t0
    text = render(res, args.quick)
    out = args.out or (None if args.quick else str(HERE / "RESULTS.md"))
    if out:
        Path(out).write_text(text)
        print(f"wrote {out}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    if args.json:
        Path(args.json).write_text(json.dumps(_jsonable(res), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
