//! Number formats shared by the reports.

/// A signed K: `0`, four decimals from 1e-3 up, else one significant digit in exponent form.
pub(crate) fn fmt_k(v: f64) -> String {
    if v == 0.0 {
        "0".to_owned()
    } else if v.abs() >= 1e-3 {
        format!("{v:+.4}")
    } else {
        format!("{v:+.1e}")
    }
}

/// A 1-sigma in arcsec, or "not estimable".
pub(crate) fn fmt_sigma(s: Option<f64>) -> String {
    s.map_or("not estimable".into(), |s| format!("{s:.3}"))
}

/// `n` as a percentage of `of` ("-" of nothing).
pub(crate) fn pct(n: u64, of: u64) -> String {
    if of == 0 {
        "-".to_owned()
    } else {
        format!("{:.1} %", 100.0 * n as f64 / of as f64)
    }
}

/// Collapses the runs of spaces a `\`-continued string literal leaves.
pub(crate) fn squash(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
