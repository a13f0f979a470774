//! Seeded k-means++ used to initialise the Gaussian components.
//!
//! As in the thesis's toolbox (`mixgauss_init`), Q·M clusters are found on the pooled training
//! samples and cluster `c` becomes component `(state c mod Q, mixture c div Q)`. Unlike the
//! toolbox, clustering runs on standardised features (each divided by its standard deviation)
//! so that a channel in large raw units does not decide the clusters alone.

use rand::RngExt;

/// Result of k-means: centroids are not returned because the caller recomputes means and
/// covariances in raw units from the labels.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct KMeans {
    /// Cluster index of every pooled sample.
    pub labels: Vec<usize>,
}

fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// k-means++ seeding followed by Lloyd iterations on the row-major `n x d` matrix `x`.
/// Requires `n >= k >= 1`. An emptied cluster is re-seeded at the sample farthest from its
/// centroid, so every cluster ends with at least one member when `n >= k`.
pub(crate) fn kmeans<R: rand::Rng>(x: &[f64], d: usize, k: usize, max_iter: usize, rng: &mut R) -> KMeans {
    let n = x.len() / d;
    let row = |i: usize| &x[i * d..(i + 1) * d];
    let mut centroids = vec![0.0; k * d];
    // k-means++: first centre uniform, the others with probability ∝ D².
    let first = rng.random_range(0..n);
    centroids[..d].copy_from_slice(row(first));
    let mut dist: Vec<f64> = (0..n).map(|i| sq_dist(row(i), &centroids[..d])).collect();
    for c in 1..k {
        let total: f64 = dist.iter().sum();
        let pick = if total > 0.0 && total.is_finite() {
            let mut u = rng.random::<f64>() * total;
            let mut chosen = n - 1;
            for (i, &w) in dist.iter().enumerate() {
                if u < w {
                    chosen = i;
                    break;
                }
                u -= w;
            }
            chosen
        } else {
            // All samples coincide with chosen centres (e.g. constant data): any sample will do.
            rng.random_range(0..n)
        };
        centroids[c * d..(c + 1) * d].copy_from_slice(row(pick));
        for i in 0..n {
            let dn = sq_dist(row(i), &centroids[c * d..(c + 1) * d]);
            if dn < dist[i] {
                dist[i] = dn;
            }
        }
    }

    let mut labels = vec![usize::MAX; n];
    let mut counts = vec![0usize; k];
    let mut sums = vec![0.0; k * d];
    for _ in 0..max_iter {
        let mut changed = false;
        for i in 0..n {
            let xi = row(i);
            let (mut best, mut arg) = (f64::INFINITY, 0);
            for c in 0..k {
                let dc = sq_dist(xi, &centroids[c * d..(c + 1) * d]);
                if dc < best {
                    best = dc;
                    arg = c;
                }
            }
            dist[i] = best;
            if labels[i] != arg {
                labels[i] = arg;
                changed = true;
            }
        }
        counts.fill(0);
        sums.fill(0.0);
        for i in 0..n {
            let c = labels[i];
            counts[c] += 1;
            for (s, v) in sums[c * d..(c + 1) * d].iter_mut().zip(row(i)) {
                *s += v;
            }
        }
        for c in 0..k {
            if counts[c] == 0 {
                // Re-seed at the farthest sample and move it over so the cluster is not empty.
                let far = (0..n).filter(|&i| counts[labels[i]] > 1).max_by(|&a, &b| dist[a].total_cmp(&dist[b]));
                if let Some(far) = far {
                    let old = labels[far];
                    counts[old] -= 1;
                    for (s, v) in sums[old * d..(old + 1) * d].iter_mut().zip(row(far)) {
                        *s -= v;
                    }
                    labels[far] = c;
                    dist[far] = 0.0;
                    counts[c] = 1;
                    sums[c * d..(c + 1) * d].copy_from_slice(row(far));
                    changed = true;
                }
            }
        }
        for c in 0..k {
            if counts[c] > 0 {
                for j in 0..d {
                    centroids[c * d + j] = sums[c * d + j] / counts[c] as f64;
                }
            }
        }
        if !changed {
            break;
        }
    }
    KMeans { labels }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn separates_blobs_and_is_seeded() {
        let mut x = Vec::new();
        for i in 0..30 {
            let e = (i as f64 * 0.37).sin() * 0.1;
            x.extend([0.0 + e, 0.0 - e]);
            x.extend([10.0 + e, 10.0 + e]);
            x.extend([-10.0 - e, 10.0 + e]);
        }
        let a = kmeans(&x, 2, 3, 100, &mut ChaCha8Rng::seed_from_u64(1));
        let b = kmeans(&x, 2, 3, 100, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(a, b);
        for i in 0..30 {
            assert_eq!(a.labels[3 * i], a.labels[0]);
            assert_eq!(a.labels[3 * i + 1], a.labels[1]);
            assert_eq!(a.labels[3 * i + 2], a.labels[2]);
        }
        let mut l = vec![a.labels[0], a.labels[1], a.labels[2]];
        l.sort();
        assert_eq!(l, vec![0, 1, 2]);
    }

    #[test]
    fn constant_data_gives_non_empty_clusters() {
        let x = vec![3.0; 20];
        let r = kmeans(&x, 1, 4, 50, &mut ChaCha8Rng::seed_from_u64(3));
        for c in 0..4 {
            assert!(r.labels.contains(&c), "cluster {c} empty");
        }
    }
}
