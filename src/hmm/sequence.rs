//! A borrowed view of one observation sequence.

use super::error::{HmmError, Result};

/// A borrowed observation sequence: `T` samples of `D` features, stored row-major in one flat
/// `&[f64]` (sample `t`, feature `d` is `data[t * D + d]`).
///
/// Why a flat view: the feature layer produces windows as contiguous buffers (and Arrow/Parquet
/// list columns are flat), so a view avoids copying into `Vec<Vec<f64>>` and keeps the EM inner
/// loops cache-friendly. Creating a view only checks the shape; finiteness is checked by the model
/// when it fits or scores, so the error can name the sequence index in the batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sequence<'a> {
    data: &'a [f64],
    n_features: usize,
}

impl<'a> Sequence<'a> {
    /// Wraps a row-major `T x n_features` buffer. Fails if `n_features == 0` or the length is not a
    /// multiple of `n_features`. An empty buffer is accepted here (T = 0) and rejected by
    /// fit/score with [`HmmError::EmptySequence`], which names the sequence.
    pub fn new(data: &'a [f64], n_features: usize) -> Result<Self> {
        if n_features == 0 {
            return Err(HmmError::ZeroFeatures);
        }
        if !data.len().is_multiple_of(n_features) {
            return Err(HmmError::RaggedSequence { len: data.len(), n_features });
        }
        Ok(Self { data, n_features })
    }

    /// Number of samples `T`.
    pub fn len(&self) -> usize {
        self.data.len() / self.n_features
    }

    /// True when the sequence has no samples.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Number of features `D`.
    pub fn n_features(&self) -> usize {
        self.n_features
    }

    /// The flat row-major buffer.
    pub fn data(&self) -> &'a [f64] {
        self.data
    }

    /// Sample `t` as a `D`-slice. Panics if `t >= len()` (an indexing bug, not a data error).
    pub fn sample(&self, t: usize) -> &'a [f64] {
        &self.data[t * self.n_features..(t + 1) * self.n_features]
    }
}

/// Checks a batch of sequences: non-empty batch, T >= 1, one common dimension (or `expected`),
/// finite samples. Returns the dimension and the total number of samples.
pub(crate) fn validate(seqs: &[Sequence<'_>], expected: Option<usize>) -> Result<(usize, usize)> {
    let first = seqs.first().ok_or(HmmError::NoData)?;
    let d = expected.unwrap_or(first.n_features);
    let mut total = 0;
    for (s, seq) in seqs.iter().enumerate() {
        if seq.n_features != d {
            return Err(HmmError::DimensionMismatch { sequence: s, expected: d, found: seq.n_features });
        }
        if seq.is_empty() {
            return Err(HmmError::EmptySequence { sequence: s });
        }
        if let Some(i) = seq.data.iter().position(|v| !v.is_finite()) {
            return Err(HmmError::NonFiniteSample { sequence: s, sample: i / d, feature: i % d, value: seq.data[i] });
        }
        total += seq.len();
    }
    Ok((d, total))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_shape() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let s = Sequence::new(&v, 3).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s.sample(1), &[4.0, 5.0, 6.0]);
        assert!(matches!(Sequence::new(&v, 4), Err(HmmError::RaggedSequence { .. })));
        assert!(matches!(Sequence::new(&v, 0), Err(HmmError::ZeroFeatures)));
    }

    #[test]
    fn validate_names_sequence_and_sample() {
        let a = [1.0, 2.0];
        let b = [1.0, 2.0, f64::NAN, 0.0];
        let seqs = [Sequence::new(&a, 2).unwrap(), Sequence::new(&b, 2).unwrap()];
        match validate(&seqs, None).unwrap_err() {
            HmmError::NonFiniteSample { sequence, sample, feature, .. } => {
                assert_eq!((sequence, sample, feature), (1, 1, 0))
            }
            e => panic!("unexpected {e}"),
        }
        let e: [f64; 0] = [];
        let seqs = [Sequence::new(&a, 2).unwrap(), Sequence::new(&e, 2).unwrap()];
        assert_eq!(validate(&seqs, None).unwrap_err(), HmmError::EmptySequence { sequence: 1 });
        assert_eq!(validate(&[], None).unwrap_err(), HmmError::NoData);
        let seqs = [Sequence::new(&a, 2).unwrap()];
        assert!(matches!(validate(&seqs, Some(3)), Err(HmmError::DimensionMismatch { .. })));
    }
}
