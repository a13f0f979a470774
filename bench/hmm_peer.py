#!/usr/bin/env python3
"""Rust GMM-HMM vs hmmlearn 0.3.3 GMMHMM on identical data and starting parameters.

Shape (issue 5): Q = 4 states, M = 2 components, full covariance, D = 3 features,
40 sequences x 100 samples, exactly 40 EM iterations (hmmlearn tol = -inf so a decrease
cannot stop it; Rust tol = 0), single-threaded. Data are sampled (seeded) from a known
GMM-HMM; starting parameters are seeded too and handed to both implementations.

hmmlearn 0.3.3 centres the covariance scatter on the *old* means (REFERENCE.md section 4),
so after the first M-step the two trajectories differ: the first-iteration log-likelihood
must agree (same starting parameters), the final ones are reported side by side.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

# Shapes: "issue5" (the original peer comparison) and "nightly" (one model of the nightly
# pipeline's surface channel set: eight channels, ~300 two-second windows at 100 Hz).
SHAPES = {"issue5": (4, 2, 3, 40, 100, 40), "nightly": (4, 2, 8, 300, 200, 40)}
Q, M, D, N_SEQ, T, N_ITER = SHAPES["issue5"]


def make_problem(seed):
    rng = np.random.default_rng(seed)
    # Ground truth: well separated state centres, two components per state.
    centres = rng.normal(0.0, 3.0, size=(Q, D))
    means = centres[:, None, :] + rng.normal(0.0, 0.7, size=(Q, M, D))
    covs = np.empty((Q, M, D, D))
    for i in range(Q):
        for k in range(M):
            a = rng.normal(0.0, 0.4, size=(D, D))
            covs[i, k] = a @ a.T + 0.2 * np.eye(D)
    trans = np.full((Q, Q), 0.1 / (Q - 1)) + np.eye(Q) * (0.9 - 0.1 / (Q - 1))
    start = np.full(Q, 1.0 / Q)
    weights = rng.dirichlet(np.ones(M) * 3.0, size=Q)
    seqs = []
    for _ in range(N_SEQ):
        x = np.empty((T, D))
        s = rng.choice(Q, p=start)
        for t in range(T):
            if t > 0:
                s = rng.choice(Q, p=trans[s])
            k = rng.choice(M, p=weights[s])
            x[t] = rng.multivariate_normal(means[s, k], covs[s, k])
        seqs.append(x)
    X = np.concatenate(seqs)
    # Starting parameters (shared by both sides): perturbed true means (random data points
    # as means let a component collapse within 40 exact-ML iterations, which hmmlearn only
    # survives with "null eigenvalue" warnings), pooled covariance, uniform weights and start,
    # sticky random transitions.
    means0 = means + rng.normal(0.0, 0.5, size=means.shape)
    covs0 = np.tile(np.cov(X.T, bias=True), (Q, M, 1, 1))
    trans0 = rng.uniform(0.5, 1.5, size=(Q, Q)) + 2.0 * np.eye(Q)
    trans0 /= trans0.sum(axis=1, keepdims=True)
    start0 = np.full(Q, 1.0 / Q)
    weights0 = np.full((Q, M), 1.0 / M)
    return seqs, dict(start=start0, trans=trans0, weights=weights0, means=means0, covs=covs0)


def run_hmmlearn(seqs, p0, repeats, score_repeats=50):
    from hmmlearn.hmm import GMMHMM

    X = np.concatenate(seqs)
    lengths = [len(s) for s in seqs]

    def fresh():
        m = GMMHMM(n_components=Q, n_mix=M, covariance_type="full", n_iter=N_ITER, tol=-np.inf,
                   init_params="", params="stmcw", random_state=0)
        m.startprob_ = p0["start"].copy()
        m.transmat_ = p0["trans"].copy()
        m.weights_ = p0["weights"].copy()
        m.means_ = p0["means"].copy()
        m.covars_ = p0["covs"].copy()
        return m

    ll0 = fresh().score(X, lengths)
    fit_times = []
    model = None
    for _ in range(repeats):
        m = fresh()
        t0 = time.perf_counter()
        m.fit(X, lengths)
        fit_times.append(time.perf_counter() - t0)
        model = m
    score_times = []
    for _ in range(score_repeats):
        t0 = time.perf_counter()
        final = model.score(X, lengths)
        score_times.append(time.perf_counter() - t0)
    return dict(fit_seconds_min=min(fit_times), fit_seconds_all=fit_times, score_seconds_min=min(score_times),
                n_iter=model.monitor_.iter, log_likelihoods=list(model.monitor_.history),
                initial_log_likelihood=ll0, final_log_likelihood=final)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--manifest", default=os.environ.get("HMM_BENCH_MANIFEST",
                    os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "Cargo.toml")))
    ap.add_argument("--seed", type=int, default=20261213)
    ap.add_argument("--floor", default="none", help='Rust covariance floor: "none" (exact ML), "toolbox" or a relative factor')
    ap.add_argument("--repeats", type=int, default=3,
                    help="hmmlearn fit repeats (min is reported; Rust repeats 20 fits and 200 scorings, hmmlearn 50 scorings; 3, 10 and 5 for the nightly shape)")
    ap.add_argument("--shape", choices=sorted(SHAPES), default="issue5",
                    help="problem shape: issue5 = Q4 M2 full D3 40x100; nightly = Q4 M2 full D8 300x200")
    ap.add_argument("--rust-only", action="store_true", help="time the Rust side only (no hmmlearn run)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "out"))
    args = ap.parse_args()
    global Q, M, D, N_SEQ, T, N_ITER
    Q, M, D, N_SEQ, T, N_ITER = SHAPES[args.shape]
    fit_repeats = 20 if args.shape == "issue5" else 3

    seqs, p0 = make_problem(args.seed)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "hmm_bench_input.json")
    floor = args.floor if args.floor in ("none", "toolbox") else float(args.floor)
    with open(path, "w") as f:
        json.dump(dict(n_features=D, sequences=[s.ravel().tolist() for s in seqs], n_iter=N_ITER, floor=floor,
                       score_repeats=200 if args.shape == "issue5" else 10, fit_repeats=fit_repeats,
                       model=dict(n_states=Q, n_mix=M, n_features=D, covariance_type="full",
                                  start=p0["start"].tolist(), transitions=p0["trans"].ravel().tolist(),
                                  weights=p0["weights"].ravel().tolist(), means=p0["means"].ravel().tolist(),
                                  covariances=p0["covs"].ravel().tolist())), f)

    # Build first so compile time never enters a timing; the example times itself.
    cargo = ["cargo", "run", "--quiet", "--release", "--manifest-path", args.manifest, "--example", "hmm_bench", "--"]
    subprocess.run(["cargo", "build", "--quiet", "--release", "--manifest-path", args.manifest, "--example", "hmm_bench"],
                   check=True)
    rust = json.loads(subprocess.run(cargo + [path], check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1])
    if args.rust_only:
        print(json.dumps(dict(shape=args.shape, fit_seconds_min=rust["fit_seconds_min"],
                              score_seconds_min=rust["score_seconds_min"],
                              first_ll=rust["log_likelihoods"][0], final_ll=rust["final_log_likelihood"])))
        return
    py = run_hmmlearn(seqs, p0, args.repeats, 50 if args.shape == "issue5" else 5)

    def machine():
        model = ""
        try:
            out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
            model = next((l.split(":", 1)[1].strip() for l in out.splitlines() if l.startswith("Model name")), "")
        except OSError:
            pass
        return f"nproc={os.cpu_count()} cpu='{model}'"

    print(f"# GMM-HMM benchmark: Q={Q} M={M} full D={D}, {N_SEQ}x{T} samples, {N_ITER} EM iterations, single thread")
    print(f"# {machine()}  python={sys.version.split()[0]}  numpy={np.__version__}")
    print(f"{'metric':<34}{'hmmlearn 0.3.3':>18}{'rust':>18}{'ratio':>10}")
    rows = [(f"fit {N_ITER} iter (s, min)", py["fit_seconds_min"], rust["fit_seconds_min"]),
            (f"score {N_SEQ} seqs (s, min)", py["score_seconds_min"], rust["score_seconds_min"])]
    for name, a, b in rows:
        print(f"{name:<34}{a:>18.6f}{b:>18.6f}{a / b:>9.1f}x")
    print(f"{'EM iterations run':<34}{py['n_iter']:>18d}{rust['n_iter']:>18d}")
    print(f"{'LL at iteration 1 (same start)':<34}{py['log_likelihoods'][0]:>18.6f}{rust['log_likelihoods'][0]:>18.6f}"
          f"{'  diff %.2e' % abs(py['log_likelihoods'][0] - rust['log_likelihoods'][0])}")
    print(f"{'final LL':<34}{py['final_log_likelihood']:>18.6f}{rust['final_log_likelihood']:>18.6f}")
    print("# final LLs differ by design: hmmlearn 0.3.3 centres the covariance scatter on the old means;")
    print(f"# rust floor = {args.floor!r} ('none' = exact ML).")
    print(json.dumps(dict(hmmlearn=py, rust=rust, machine=machine()), default=float), file=open(os.path.join(args.out, "hmm_peer_result.json"), "w"))


if __name__ == "__main__":
    main()
