//! Model terms: monomials in the factors, parsed from strings like `"1"`, `"x1"`, `"x1^2"`, `"x1*x2"`.

use serde::{Deserialize, Serialize};
use std::fmt;

use super::error::{DoeError, invalid};

/// A monomial ∏ x_i^{e_i} over the factors (all exponents 0 is the intercept).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Monomial {
    /// Exponent of each factor.
    pub exponents: Vec<u32>,
}

impl Monomial {
    /// The intercept for `k` factors.
    pub fn intercept(k: usize) -> Self {
        Monomial { exponents: vec![0; k] }
    }

    /// x_i^e for `k` factors (`i` 0-based).
    pub fn power(k: usize, i: usize, e: u32) -> Self {
        let mut exponents = vec![0; k];
        exponents[i] = e;
        Monomial { exponents }
    }

    /// Total degree.
    pub fn degree(&self) -> u32 {
        self.exponents.iter().sum()
    }

    /// Parses `1`, `x3`, `x1^2*x2`, or the same with factor names (`D1*D2`, `D1^2`); factor `i` is
    /// `x{i+1}` (1-based) or `names[i]`. Spaces are ignored; repeated factors multiply (`x1*x1` = `x1^2`).
    pub fn parse(text: &str, names: &[String]) -> Result<Monomial, DoeError> {
        let k = names.len();
        let bad = |hint: String| DoeError::BadTerm { term: text.to_string(), hint };
        let t: String = text.chars().filter(|c| !c.is_whitespace()).collect();
        if t.is_empty() {
            return Err(bad("empty term; use \"1\" for the intercept".into()));
        }
        let mut m = Monomial::intercept(k);
        if t == "1" {
            return Ok(m);
        }
        for factor in t.split('*') {
            let (base, exp) = match factor.split_once('^') {
                Some((b, e)) => {
                    let e: u32 = e.parse().map_err(|_| bad(format!("exponent `{e}` is not a positive integer")))?;
                    if e == 0 {
                        return Err(bad("exponent 0; drop the factor instead".into()));
                    }
                    (b, e)
                }
                None => (factor, 1),
            };
            let idx = if let Some(i) = names.iter().position(|n| n == base) {
                i
            } else if let Some(num) = base.strip_prefix('x').and_then(|s| s.parse::<usize>().ok()) {
                if num == 0 || num > k {
                    return Err(bad(format!("`{base}` is out of range: factors are x1..x{k}")));
                }
                num - 1
            } else {
                return Err(bad(format!("unknown factor `{base}`; use x1..x{k} or one of {names:?}")));
            };
            m.exponents[idx] += exp;
        }
        Ok(m)
    }

    /// Value at coordinates `x`.
    pub fn eval(&self, x: &[f64]) -> f64 {
        self.exponents.iter().zip(x).fold(1.0, |acc, (&e, &v)| if e == 0 { acc } else { acc * v.powi(e as i32) })
    }

    /// ∂/∂x_j at `x`.
    pub fn derivative(&self, j: usize, x: &[f64]) -> f64 {
        let e = self.exponents[j];
        if e == 0 {
            return 0.0;
        }
        let mut m = self.clone();
        m.exponents[j] -= 1;
        e as f64 * m.eval(x)
    }
}

impl fmt::Display for Monomial {
    /// `1`, `x1`, `x1^2*x2` (1-based factor indices).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let parts: Vec<String> = self
            .exponents
            .iter()
            .enumerate()
            .filter(|(_, e)| **e > 0)
            .map(|(i, &e)| if e == 1 { format!("x{}", i + 1) } else { format!("x{}^{e}", i + 1) })
            .collect();
        if parts.is_empty() { write!(f, "1") } else { write!(f, "{}", parts.join("*")) }
    }
}

/// Which terms a response surface has (`model = "quadratic"` or `model = ["1", "x1", ...]` in TOML).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ModelSpec {
    /// A named polynomial order.
    Named(ModelOrder),
    /// An explicit list of monomials, e.g. a reduced cubic.
    Terms(Vec<String>),
}

impl Default for ModelSpec {
    fn default() -> Self {
        ModelSpec::Named(ModelOrder::Quadratic)
    }
}

/// Full polynomial models by order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelOrder {
    /// 1, x_i.
    Linear,
    /// 1, x_i, x_i·x_j.
    Interaction,
    /// 1, x_i, x_i·x_j, x_i² (the default).
    Quadratic,
    /// Every monomial of degree ≤ 3.
    Cubic,
}

impl ModelSpec {
    /// The monomials for `names.len()` factors, in order; duplicates are an error.
    pub fn terms(&self, names: &[String]) -> Result<Vec<Monomial>, DoeError> {
        let k = names.len();
        let terms = match self {
            ModelSpec::Named(o) => polynomial(k, *o),
            ModelSpec::Terms(list) => {
                if list.is_empty() {
                    return Err(invalid("model", "[]", "list at least one term, e.g. [\"1\", \"x1\"]"));
                }
                let mut out: Vec<Monomial> = Vec::new();
                for t in list {
                    let m = Monomial::parse(t, names)?;
                    if out.contains(&m) {
                        return Err(DoeError::BadTerm { term: t.clone(), hint: format!("duplicate of `{m}`") });
                    }
                    out.push(m);
                }
                out
            }
        };
        Ok(terms)
    }
}

/// Full polynomial of order `o` in `k` factors: intercept, linear, two-factor interactions, squares
/// (and, for cubic, every degree-3 monomial) in that order.
pub fn polynomial(k: usize, o: ModelOrder) -> Vec<Monomial> {
    let mut out = vec![Monomial::intercept(k)];
    out.extend((0..k).map(|i| Monomial::power(k, i, 1)));
    if o == ModelOrder::Linear {
        return out;
    }
    for i in 0..k {
        for j in i + 1..k {
            let mut m = Monomial::power(k, i, 1);
            m.exponents[j] = 1;
            out.push(m);
        }
    }
    if o == ModelOrder::Interaction {
        return out;
    }
    out.extend((0..k).map(|i| Monomial::power(k, i, 2)));
    if o == ModelOrder::Cubic {
        let mut cubic = Vec::new();
        for i in 0..k {
            for j in i..k {
                for l in j..k {
                    let mut m = Monomial::intercept(k);
                    m.exponents[i] += 1;
                    m.exponents[j] += 1;
                    m.exponents[l] += 1;
                    cubic.push(m);
                }
            }
        }
        out.extend(cubic);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(k: usize) -> Vec<String> {
        (1..=k).map(|i| format!("f{i}")).collect()
    }

    #[test]
    fn parse_and_display() {
        let n = names(3);
        for (s, e) in [
            ("1", vec![0, 0, 0]),
            ("x1", vec![1, 0, 0]),
            ("x1^2", vec![2, 0, 0]),
            ("x1*x2", vec![1, 1, 0]),
            ("x1^2*x2", vec![2, 1, 0]),
            (" x3 * x1 ", vec![1, 0, 1]),
            ("x2*x2", vec![0, 2, 0]),
            ("f1*f3^2", vec![1, 0, 2]),
        ] {
            assert_eq!(Monomial::parse(s, &n).unwrap().exponents, e, "{s}");
        }
        assert_eq!(Monomial::parse("x1^2*x2", &n).unwrap().to_string(), "x1^2*x2");
        assert_eq!(Monomial::parse("1", &n).unwrap().to_string(), "1");
        for bad in ["", "x0", "x4", "y1", "x1^", "x1^0", "x1^-1", "x1**x2"] {
            assert!(Monomial::parse(bad, &n).is_err(), "{bad}");
        }
    }

    #[test]
    fn eval_and_derivative() {
        let m = Monomial::parse("x1^2*x2", &names(2)).unwrap();
        assert_eq!(m.eval(&[3.0, 2.0]), 18.0);
        assert_eq!(m.derivative(0, &[3.0, 2.0]), 12.0);
        assert_eq!(m.derivative(1, &[3.0, 2.0]), 9.0);
        assert_eq!(Monomial::intercept(2).eval(&[5.0, 5.0]), 1.0);
    }

    #[test]
    fn polynomial_term_counts() {
        // quadratic: (k+1)(k+2)/2; cubic: (k+1)(k+2)(k+3)/6
        for k in 1..=5 {
            assert_eq!(polynomial(k, ModelOrder::Linear).len(), k + 1);
            assert_eq!(polynomial(k, ModelOrder::Interaction).len(), 1 + k + k * (k - 1) / 2);
            assert_eq!(polynomial(k, ModelOrder::Quadratic).len(), (k + 1) * (k + 2) / 2);
            assert_eq!(polynomial(k, ModelOrder::Cubic).len(), (k + 1) * (k + 2) * (k + 3) / 6);
        }
        let spec = ModelSpec::Terms(vec!["1".into(), "x1".into(), "x1".into()]);
        assert!(spec.terms(&names(2)).is_err());
    }
}
