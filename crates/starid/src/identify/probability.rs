//! The binomial tail of the verification's false-match rule.

/// `P(X >= k)` for `X ~ Binomial(n, p)`.
pub(crate) fn binomial_tail(n: usize, k: usize, p: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    if k > n {
        return 0.0;
    }
    if p >= 1.0 {
        return 1.0;
    }
    // Sum the terms from k upward, each from the previous by the ratio of binomial terms.
    let q = 1.0 - p;
    let mut log_term = ln_choose(n, k) + k as f64 * p.ln() + (n - k) as f64 * q.ln();
    let mut sum = 0.0;
    for i in k..=n {
        sum += log_term.exp();
        if i < n {
            log_term += ((n - i) as f64 / (i + 1) as f64).ln() + p.ln() - q.ln();
        }
    }
    sum.min(1.0)
}

fn ln_choose(n: usize, k: usize) -> f64 {
    (0..k).map(|i| ((n - i) as f64 / (i + 1) as f64).ln()).sum()
}
