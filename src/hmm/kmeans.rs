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
    dispatch_dim!(d, D => kmeans_d::<D, R>(x, d, k, max_iter, rng), _ => kmeans_d::<0, R>(x, d, k, max_iter, rng))
}

/// [`kmeans`] with the dimension fixed at compile time (`D > 0`) or read at run time (`D = 0`):
/// a constant `d` unrolls the distance sums, which dominate initialisation (n·k·d per Lloyd
/// iteration). The arithmetic is the same in both, so are the labels.
#[inline(always)]
fn kmeans_d<const D: usize, R: rand::Rng>(x: &[f64], d: usize, k: usize, max_iter: usize, rng: &mut R) -> KMeans {
    let d = if D == 0 { d } else { D };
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

    lloyd::<D>(x, d, k, max_iter, centroids, dist)
}

/// Lloyd iterations from the seeded `centroids`; `dist` holds each sample's squared distance
/// to its nearest seed.
#[inline(always)]
fn lloyd<const D: usize>(
    x: &[f64],
    d: usize,
    k: usize,
    max_iter: usize,
    mut centroids: Vec<f64>,
    mut dist: Vec<f64>,
) -> KMeans {
    let d = if D == 0 { d } else { D };
    let n = x.len() / d;
    let row = |i: usize| &x[i * d..(i + 1) * d];
    let mut labels = vec![usize::MAX; n];
    let mut counts = vec![0usize; k];
    let mut sums = vec![0.0; k * d];
    // Hamerly's bounds (Hamerly 2010, "Making k-means even faster"): `upper[i]` ≥ the distance
    // from sample i to its centroid, `lower[i]` ≤ the distance to every other centroid. A sample
    // whose bounds prove that its centroid is still the strictly nearest keeps its label without
    // computing a distance; every other sample gets the full scan of plain Lloyd. The proof is
    // only accepted with a relative margin (`SLACK`) far above the rounding of the bounds, so
    // the labels, and hence every centroid and the iteration count, are exactly those of
    // plain Lloyd.
    const SLACK: f64 = 1e-9;
    let mut upper = vec![f64::INFINITY; n];
    let mut lower = vec![0.0; n];
    let mut half_gap = vec![0.0; k];
    let mut moved = vec![0.0; k];
    let mut previous = centroids.clone();
    let proven = |bound: f64, u: f64| bound - u > SLACK * (bound + u);
    for _ in 0..max_iter {
        let mut changed = false;
        // Half the distance from each centroid to its nearest other centroid.
        for c in 0..k {
            let cc = &centroids[c * d..(c + 1) * d];
            half_gap[c] = (0..k)
                .filter(|&o| o != c)
                .map(|o| sq_dist(cc, &centroids[o * d..(o + 1) * d]).sqrt())
                .fold(f64::INFINITY, f64::min)
                * 0.5;
        }
        for i in 0..n {
            let xi = row(i);
            let a = labels[i];
            if a != usize::MAX {
                let bound = half_gap[a].max(lower[i]);
                if proven(bound, upper[i]) {
                    continue;
                }
                upper[i] = sq_dist(xi, &centroids[a * d..(a + 1) * d]).sqrt();
                if proven(bound, upper[i]) {
                    continue;
                }
            }
            let (mut best, mut arg, mut second) = (f64::INFINITY, 0, f64::INFINITY);
            for c in 0..k {
                let dc = sq_dist(xi, &centroids[c * d..(c + 1) * d]);
                if dc < best {
                    second = best;
                    best = dc;
                    arg = c;
                } else if dc < second {
                    second = dc;
                }
            }
            dist[i] = best;
            upper[i] = best.sqrt();
            lower[i] = second.sqrt();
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
        if counts.contains(&0) {
            // Re-seeding needs every sample's distance to its centroid, which the skipped
            // samples did not compute: the same sums as the full scan's.
            for i in 0..n {
                dist[i] = sq_dist(row(i), &centroids[labels[i] * d..(labels[i] + 1) * d]);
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
                    // Its centroid will be itself; nothing is known of the others.
                    upper[far] = 0.0;
                    lower[far] = 0.0;
                    counts[c] = 1;
                    sums[c * d..(c + 1) * d].copy_from_slice(row(far));
                    changed = true;
                }
            }
        }
        previous.copy_from_slice(&centroids);
        for c in 0..k {
            if counts[c] > 0 {
                for j in 0..d {
                    centroids[c * d + j] = sums[c * d + j] / counts[c] as f64;
                }
            }
            moved[c] = sq_dist(&previous[c * d..(c + 1) * d], &centroids[c * d..(c + 1) * d]).sqrt();
        }
        if !changed {
            break;
        }
        // Triangle inequality: a sample's centroid came at most `moved[a]` closer or farther,
        // every other centroid at most the largest move closer.
        let max_move = moved.iter().copied().fold(0.0, f64::max);
        for i in 0..n {
            upper[i] += moved[labels[i]];
            lower[i] = (lower[i] - max_move).max(0.0);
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

    /// Plain Lloyd (every distance every iteration), the reference for the bounded one.
    fn lloyd_plain(x: &[f64], d: usize, k: usize, max_iter: usize, mut centroids: Vec<f64>) -> Vec<usize> {
        let n = x.len() / d;
        let row = |i: usize| &x[i * d..(i + 1) * d];
        let mut labels = vec![usize::MAX; n];
        let mut dist = vec![0.0; n];
        for _ in 0..max_iter {
            let mut changed = false;
            for i in 0..n {
                let (mut best, mut arg) = (f64::INFINITY, 0);
                for c in 0..k {
                    let dc = sq_dist(row(i), &centroids[c * d..(c + 1) * d]);
                    if dc < best {
                        (best, arg) = (dc, c);
                    }
                }
                dist[i] = best;
                changed |= labels[i] != arg;
                labels[i] = arg;
            }
            let mut counts = vec![0usize; k];
            let mut sums = vec![0.0; k * d];
            for i in 0..n {
                counts[labels[i]] += 1;
                for j in 0..d {
                    sums[labels[i] * d + j] += row(i)[j];
                }
            }
            for c in 0..k {
                if counts[c] == 0 {
                    let far = (0..n).filter(|&i| counts[labels[i]] > 1).max_by(|&a, &b| dist[a].total_cmp(&dist[b]));
                    if let Some(far) = far {
                        let old = labels[far];
                        counts[old] -= 1;
                        for j in 0..d {
                            sums[old * d + j] -= row(far)[j];
                        }
                        (labels[far], dist[far], counts[c]) = (c, 0.0, 1);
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
        labels
    }

    #[test]
    fn bounded_lloyd_gives_exactly_the_labels_of_plain_lloyd() {
        // Overlapping blobs (many samples near a boundary, many iterations) and seeds that
        // include a duplicate centre, so one cluster empties and is re-seeded.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (d, k) in [(2usize, 5usize), (3, 8), (8, 8), (9, 4)] {
            let n = 900;
            let x: Vec<f64> = (0..n * d)
                .map(|e| ((e / d) % k) as f64 * 0.8 + rng.random::<f64>() * 2.0 - 1.0 + (e % d) as f64 * 0.1)
                .collect();
            let mut seeds: Vec<f64> = (0..k).flat_map(|c| x[c * 37 * d..(c * 37 + 1) * d].to_vec()).collect();
            seeds.copy_within(0..d, d);
            let dist: Vec<f64> = (0..n)
                .map(|i| {
                    (0..k)
                        .map(|c| sq_dist(&x[i * d..(i + 1) * d], &seeds[c * d..(c + 1) * d]))
                        .fold(f64::INFINITY, f64::min)
                })
                .collect();
            let bounded = dispatch_dim!(d, D => lloyd::<D>(&x, d, k, 200, seeds.clone(), dist.clone()), _ => lloyd::<0>(&x, d, k, 200, seeds.clone(), dist.clone()));
            assert_eq!(bounded.labels, lloyd_plain(&x, d, k, 200, seeds), "d = {d}, k = {k}");
        }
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
