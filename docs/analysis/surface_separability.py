"""How much of the label can any window classifier get from the surface windows?

Reads a features output root (`windows` and `runs`), describes each window by level-free
descriptors, and cross-validates two off-the-shelf classifiers on the features stage's own
grouped folds (partition `fold`: whole runs), so the figures compare with `evaluate`'s:

* per channel: log std, log std of the first difference, log power in seven bands
  (0–0.5, 0.5–1.5, 1.5–3, 3–6, 6–12, 12–25, 25–50 Hz, Hann window), skewness and kurtosis,
  all of the window with its mean removed (the windows are level-free already with
  `levels = "relative"`);
* logistic regression (scikit-learn, standardised inputs) over all labels, and gradient-boosted
  trees (HistGradientBoostingClassifier) on the hardest pair, normal against whirl_high.

Also the operating-point baseline (Gaussian NB on each window's run setpoints, as `evaluate`)
and the shifted-envelope splits (each label's runs split at its own median rpm / WOB).

Usage: python surface_separability.py OUT_ROOT [NOISE_LEVEL]   (default uniform_10pct_global)
Needs numpy, pyarrow, pandas, scikit-learn. docs/stages/ml.md cites its output.
"""
import json
import sys

import numpy as np
import pyarrow.dataset as ds
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import f1_score
from sklearn.naive_bayes import GaussianNB
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

BANDS_HZ = [(0, 0.5), (0.5, 1.5), (1.5, 3), (3, 6), (6, 12), (12, 25), (25, 50)]


def descriptors(windows, channels, rate_hz):
    out = []
    for row in windows:
        f = []
        for c in channels:
            x = np.asarray(row[c]) - np.mean(row[c])
            d = np.diff(x)
            f += [np.log(x.std() + 1e-9), np.log(d.std() + 1e-9)]
            p = np.abs(np.fft.rfft(x * np.hanning(len(x)))) ** 2
            fr = np.fft.rfftfreq(len(x), 1.0 / rate_hz)
            f += [np.log(p[(fr >= lo) & (fr < hi)].sum() + 1e-9) for lo, hi in BANDS_HZ]
            s = x.std() + 1e-12
            f += [((x / s) ** 3).mean(), ((x / s) ** 4).mean()]
        out.append(f)
    return np.array(out)


def grouped_cv(model, x, y, fold):
    pred = np.empty(len(y), dtype=object)
    for f in sorted(set(fold)):
        te = fold == f
        pred[te] = model().fit(x[~te], y[~te]).predict(x[te])
    return pred


def main():
    root = sys.argv[1]
    noise = sys.argv[2] if len(sys.argv) > 2 else "uniform_10pct_global"
    w = ds.dataset(f"{root}/windows", partitioning="hive").to_table()
    w = w.filter((ds.field("noise") == noise) & (~ds.field("fault"))).to_pylist()
    runs = {r["run_id"]: r for r in ds.dataset(f"{root}/runs").to_table().to_pylist()}
    skip = {"window_id", "run_id", "label", "window", "t_start_s", "fault", "noise", "fold"}
    channels = [c for c in w[0] if c not in skip]
    with open(f"{root}/windows/_manifest.json") as f:
        rate_hz = json.load(f)["window_spec"]["sample_rate_hz"]
    x = descriptors(w, channels, rate_hz)
    y = np.array([r["label"] for r in w])
    fold = np.array([r["fold"] for r in w])
    labels = sorted(set(y))
    lr = lambda: make_pipeline(StandardScaler(), LogisticRegression(max_iter=3000))
    pred = grouped_cv(lr, x, y, fold)
    print(f"{noise}: {len(y)} windows, {len(channels)} channels, {x.shape[1]} descriptors")
    print(f"logistic regression, grouped folds: macro-F1 {f1_score(y, pred, average='macro'):.3f}")
    for l, v in zip(labels, f1_score(y, pred, average=None, labels=labels)):
        print(f"  {l:20s} F1 {v:.3f}")
    op = np.array([[runs[r["run_id"]]["rpm_setpoint"], runs[r["run_id"]]["wob_n"]] for r in w])
    print(f"operating-point baseline (Gaussian NB on rpm, WOB): macro-F1 "
          f"{f1_score(y, grouped_cv(GaussianNB, op, y, fold), average='macro'):.3f}")
    for i, axis in enumerate(("rpm", "wob")):
        low = np.zeros(len(y), bool)
        for l in labels:
            m = y == l
            low[m] = op[m, i] < np.median(np.unique(op[m, i]))
        for name, (tr, te) in (("up", (low, ~low)), ("down", (~low, low))):
            p = lr().fit(x[tr], y[tr]).predict(x[te])
            print(f"shift {axis} {name}: macro-F1 {f1_score(y[te], p, average='macro'):.3f}")
    pair = np.isin(y, ["normal", "whirl_high"])
    if pair.sum():
        hgb = lambda: HistGradientBoostingClassifier(max_iter=300, learning_rate=0.05, random_state=0)
        p = grouped_cv(hgb, x[pair], y[pair], fold[pair])
        print(f"normal vs whirl_high, gradient-boosted trees: accuracy {(p == y[pair]).mean():.3f} "
              f"(chance 0.5)")


if __name__ == "__main__":
    main()
