"""Time Python rainflow counters against the Rust example on one seeded random walk.

Run through rainflow_peer.sh, which sets up the venv and builds the example.
"""
import argparse
import json
import os
import shlex
import subprocess
import tempfile
import time

import fatpack
import numpy as np
import rainflow


def best_of(fn, repeats):
    """Best wall time and best CPU time (process_time) over `repeats` runs, and the last result.

    On a shared machine the CPU time is the fairer figure; both are reported.
    """
    best, best_cpu, out = float("inf"), float("inf"), None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t)
        best_cpu = min(best_cpu, time.process_time() - c)
    return (best, best_cpu), out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--manifest", required=True, help="Cargo.toml of the crate with the example")
    ap.add_argument("--cargo", default="cargo", help="cargo command (may contain arguments)")
    ap.add_argument("--samples", type=int, default=10_000_000)
    ap.add_argument("--seed", type=int, default=20240613)
    ap.add_argument("--rust-repeats", type=int, default=5)
    args = ap.parse_args()

    # Seeded random walk: the same bytes go to every implementation.
    x = np.cumsum(np.random.default_rng(args.seed).standard_normal(args.samples))
    n = x.size
    rows = []

    # rainflow (ASTM E1049 three-point with half cycles, pure Python).
    t_count, counts = best_of(lambda: rainflow.count_cycles(x), 1)
    rf_total = sum(c for _, c in counts)
    rf_sum = sum(r * c for r, c in counts)
    t_extract, ext = best_of(lambda: list(rainflow.extract_cycles(x)), 1)
    rows.append(("rainflow.count_cycles", t_count, rf_total, rf_sum))
    rows.append(("rainflow.extract_cycles", t_extract, sum(c[2] for c in ext), sum(c[0] * c[2] for c in ext)))

    # fatpack (four-point loops + residue; numpy). Its find_reversals quantises the signal into k
    # intervals (default 64), which changes the cycles, so it is timed as documented but checked on
    # exact turning points (computed here with numpy) instead.
    def fp_documented():
        rev, _ = fatpack.find_reversals(x, k=64)
        return fatpack.find_rainflow_cycles(rev)

    t_fp, _ = best_of(fp_documented, 3)
    rows.append(("fatpack find_reversals(k=64)+find_rainflow_cycles", t_fp, float("nan"), float("nan")))

    def exact_reversals():
        d = np.diff(x)
        keep = np.flatnonzero(d != 0.0)  # plateaus collapse (a random walk has none)
        sgn = np.sign(d[keep])
        turn = keep[1:][sgn[1:] != sgn[:-1]]
        idx = np.concatenate(([0], turn, [x.size - 1]))
        return x[idx]

    t_rev, rev = best_of(exact_reversals, 3)
    t_fpc, (cyc, res) = best_of(lambda: fatpack.find_rainflow_cycles(rev), 3)
    fp_total = len(cyc) + 0.5 * (len(res) - 1)
    fp_sum = float(np.abs(cyc[:, 1] - cyc[:, 0]).sum() + 0.5 * np.abs(np.diff(res)).sum())
    rows.append(("numpy exact reversals + fatpack find_rainflow_cycles",
                 (t_rev[0] + t_fpc[0], t_rev[1] + t_fpc[1]), fp_total, fp_sum))

    with tempfile.NamedTemporaryFile(suffix=".f64", delete=False) as f:
        x.astype("<f8").tofile(f)
        path = f.name
    try:
        cmd = shlex.split(args.cargo) + ["run", "--quiet", "--release", "--manifest-path", args.manifest,
                                         "--example", "rainflow_throughput", "--", path, str(args.rust_repeats)]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1]
    finally:
        os.unlink(path)
    rust = json.loads(out)
    ra, r4, rv = rust["astm"], rust["four_point"], rust["astm_vec"]
    rows.append(("rust astm (CycleStats sink)", (ra["best_s"], ra["best_cpu_s"]), ra["total_count"], ra["sum_range"]))
    rows.append(("rust astm (Vec<Cycle>)", (rv["best_s"], rv["best_cpu_s"]), ra["total_count"], ra["sum_range"]))
    rows.append(("rust four_point (sink)", (r4["best_s"], r4["best_cpu_s"]), r4["total_count"], r4["sum_range"]))

    def agree(a, b):
        return abs(a[2] - b[2]) < 1e-9 and abs(a[3] - b[3]) <= 1e-9 * abs(b[3])

    checks = {k: bool(v) for k, v in {
        "rainflow.count_cycles == rust astm": agree(rows[0], rows[4]),
        "rainflow.extract_cycles == rust astm": agree(rows[1], rows[4]),
        "fatpack (exact reversals) == rust four_point": agree(rows[3], rows[6]),
    }.items()
    }
    ref = ra["best_cpu_s"]
    print(f"samples: {n}  seed: {args.seed}  (x rust = CPU time / rust astm sink CPU time)")
    print(f"{'implementation':54} {'wall s':>9} {'cpu s':>9} {'M/s cpu':>8} {'x rust':>7} {'Σcount':>11} {'Σcount·range':>14}")
    for name, (t, c), tot, s in rows:
        print(f"{name:54} {t:9.4f} {c:9.4f} {n / c / 1e6:8.2f} {c / ref:7.1f} {tot:11.1f} {s:14.6e}")
    for k, v in checks.items():
        print(f"{k}: {'OK' if v else 'MISMATCH'}")
    print(json.dumps({"samples": n, "rust": rust, "checks": checks,
                      "python": {r[0]: {"wall_s": r[1][0], "cpu_s": r[1][1]} for r in rows[:4]}}))
    if not all(checks.values()):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
