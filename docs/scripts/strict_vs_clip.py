#!/usr/bin/env python3
"""Strict-vs-clip table (docs/RESULTS.md) from compare-suite runs' trials.csv.

usage: strict_vs_clip.py LABEL CLIP_DIR STRICT_DIR [LABEL CLIP_DIR STRICT_DIR ...]

Per method: success (goal reached, never detected, no sample below h_min, no terrain contact),
detected trials (sampled or dense pass), trials without an initial reference, and for the
strict run the AGL figures over the trials flown and T / L over the successful trials.
"""
import csv
import statistics
import sys


def rows(d):
    with open(f"{d}/trials.csv") as f:
        return [r for r in csv.DictReader(f) if r["variant"] == "nominal"]


def by_method(rs):
    out = {}
    for r in rs:
        out.setdefault(r["method"], []).append(r)
    return out


def msd(xs, digits=1):
    if not xs:
        return "N/A"
    sd = statistics.stdev(xs) if len(xs) > 1 else 0.0
    return f"{statistics.mean(xs):.{digits}f} ± {sd:.{digits}f}"


def summary(rs):
    flown = [r for r in rs if not r["error"]]
    ok = [r for r in rs if r["success"] == "true"]
    det = [r for r in flown
           if float(r["exposure_time_s"]) > 0 or float(r["dense_exposure_time_s"]) > 0]
    return {
        "n": len(rs),
        "sr": len(ok),
        "det": len(det),
        "noplan": len(rs) - len(flown),
        "below": sum(float(r["below_min_time_s"]) > 0 for r in flown),
        "flown": len(flown),
        "crash": sum(r["crashed"] == "true" for r in flown),
        "min_agl": min((float(r["min_agl_m"]) for r in flown), default=float("nan")),
        "above": msd([float(r["above_max_time_s"]) for r in flown]),
        "T": msd([float(r["total_time_s"]) for r in ok]),
        "L": msd([float(r["path_length_m"]) for r in ok], 0),
    }


def main(args):
    print("| scenario | method | SR clip | SR strict | detected clip | detected strict | no plan clip "
          "| no plan strict | trials below h_min (strict) | terrain contact (strict) "
          "| lowest AGL strict [m] | time above h_max strict [s] | T strict [s] (successes) "
          "| L strict [m] (successes) |")
    print("|" + "---|" * 14)
    for k in range(0, len(args), 3):
        label, clip_dir, strict_dir = args[k:k + 3]
        clip, strict = by_method(rows(clip_dir)), by_method(rows(strict_dir))
        for method, srs in strict.items():
            c, s = summary(clip.get(method, [])), summary(srs)
            print(f"| {label} | {method} | {c['sr']}/{c['n']} | {s['sr']}/{s['n']} | {c['det']} "
                  f"| {s['det']} | {c['noplan']} | {s['noplan']} | {s['below']}/{s['flown']} "
                  f"| {s['crash']} | {s['min_agl']:.1f} | {s['above']} | {s['T']} | {s['L']} |")


if __name__ == "__main__":
    if len(sys.argv) < 4 or (len(sys.argv) - 1) % 3:
        sys.exit(__doc__)
    main(sys.argv[1:])
