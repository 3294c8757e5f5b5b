#!/usr/bin/env python3
"""compare.py BEFORE AFTER: are two captures of capture.sh bit-identical? Trajectories column by
column (a lock-step run's wall-clock latency columns excepted), summaries and printed figures
(paths and run ids normalized)."""
import csv, json, os, re, sys
B, A = sys.argv[1], sys.argv[2]
WALL = {"latency_ns", "compute_ns", "jitter_ns", "delay_ns"}  # wall-clock columns of a lock-step run
def rows(p):
    with open(p) as f:
        lines = [l for l in f if not l.startswith("#")]
    r = list(csv.reader(lines)); return r[0], r[1:]
def norm(text, out):
    text = text.replace(out, "OUT")
    text = re.sub(r"/\S*?/fmu/(pendulum-fmi[23]\.fmu)", r"FMU/\1", text)
    text = re.sub(r"run[_ ]id[=: ]*\"?[0-9a-f-]+", "run_id", text)
    return text
bad = 0; checked = []
for name in sorted(os.listdir(B)):
    pb, pa = os.path.join(B, name), os.path.join(A, name)
    if name.endswith(".txt") and name != "rc.txt":
        if name.startswith("run-"):
            continue  # printed latency figures are wall-clock
        tb = norm(open(pb).read(), B); ta = norm(open(pa).read(), A)
        same = tb == ta; checked.append((name, same)); bad += not same
    elif os.path.isdir(pb):
        for f in sorted(os.listdir(pb)):
            if not f.endswith(".csv"): continue
            hb, rb = rows(os.path.join(pb, f)); ha, ra = rows(os.path.join(pa, f))
            keep = [i for i, c in enumerate(hb) if c not in WALL]
            same = hb == ha and len(rb) == len(ra) and all(
                [x[i] for i in keep] == [y[i] for i in keep] for x, y in zip(rb, ra))
            checked.append((f"{name}/{f} ({len(rb)} rows, {len(keep)} of {len(hb)} columns)", same)); bad += not same
        for f in ("report.json", "summary.json"):
            fb = os.path.join(pb, f)
            if os.path.exists(fb) and name.startswith("sim-"):
                jb = norm(open(fb).read(), B); ja = norm(open(os.path.join(pa, f)).read(), A)
                same = jb == ja; checked.append((f"{name}/{f}", same)); bad += not same
for n, s in checked: print(("same   " if s else "DIFFERS"), n)
print(f"{len(checked)} compared, {bad} differ"); sys.exit(1 if bad else 0)
