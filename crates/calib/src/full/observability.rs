//! Naming what the poses do and do not determine: the diagnosis, and readable bases of the
//! unobservable and observable combinations.

use super::{CHAIN, ObservableCombination, Params, Square, UnobservableCombination};

pub(super) fn diagnose(rank: usize, n: usize, outer_span: f64, inner_span: f64) -> String {
    // A span below a microradian is no motion at all for this purpose.
    let still = |s: f64| s < 1e-6;
    if rank == n {
        if n == CHAIN {
            "all seven parameters are observable".to_owned()
        } else {
            format!("all {n} parameters are observable")
        }
    } else if rank >= CHAIN && n > CHAIN {
        format!(
            "some of the optional terms are not determined by these poses, rates and times \
             (rank {rank} of {n}); see the unobservable combinations"
        )
    } else if still(outer_span) && still(inner_span) {
        format!(
            "the gimbal did not move: only the product M C4 N C3 B at the one pose is observable \
             (rank {rank} of {n})"
        )
    } else if still(inner_span) {
        format!(
            "the inner angle did not vary: the non-orthogonality and mounting mix with the base \
             misalignment (rank {rank} of {n})"
        )
    } else if still(outer_span) {
        format!(
            "the outer angle did not vary: the base misalignment mixes with the \
             non-orthogonality and mounting (rank {rank} of {n})"
        )
    } else {
        format!("the poses are not diverse enough (rank {rank} of {n})")
    }
}

/// A readable basis of the null space: the reduced row echelon form of the null vectors
/// (in the scaled columns of the decomposition), over parameters named `names`.
pub(super) fn name_null_space(
    v: &Square,
    rank: usize,
    names: &[String],
) -> Vec<UnobservableCombination> {
    let n = v.nrows();
    readable_basis(
        (rank..n)
            .map(|c| v.column(c).iter().copied().collect())
            .collect(),
        n,
    )
    .into_iter()
    .map(|c| UnobservableCombination {
        description: describe(&c, names),
        coefficients: c,
    })
    .collect()
}

/// For a deficient verdict, a readable basis of what the poses do determine (the span of the
/// right singular vectors kept), each combination with its standard deviation under `cov`
/// (the pseudo-inverse covariance: a combination in that span has one estimate whatever the
/// unobservable part).
pub(super) fn name_observable(
    v: &Square,
    rank: usize,
    columns: &Params,
    cov: &Square,
    names: &[String],
) -> Vec<ObservableCombination> {
    let n = v.nrows();
    if rank == n {
        return Vec::new();
    }
    readable_basis(
        (0..rank)
            .map(|c| v.column(c).iter().copied().collect())
            .collect(),
        n,
    )
    .into_iter()
    .map(|c| {
        // The combination `c . x_scaled` is `(c / columns) . x` in the parameters' units.
        let cv = Params::from_fn(n, |i, _| c[i] / columns[i]);
        ObservableCombination {
            description: describe(&c, names),
            sigma: (cv.dot(&(cov * &cv))).max(0.0).sqrt(),
            coefficients: c,
        }
    })
    .collect()
}

/// A readable basis of the span of `rows`: their reduced row echelon form, with leading 1s on
/// pivot parameters in parameter order.
fn readable_basis(mut rows: Vec<Vec<f64>>, n: usize) -> Vec<Vec<f64>> {
    let k = rows.len();
    if k == 0 {
        return Vec::new();
    }
    // Threshold pivoting: at each step the pivot is, among the remaining rows and unused
    // columns, the earliest column holding an entry at least half the largest one. Earliest
    // keeps the names led by the base and non-orthogonality parameters; "at least half" bounds
    // every coefficient by 2, so that a tiny pivot cannot blow a name up.
    let mut used = vec![false; n];
    let mut pivots = Vec::with_capacity(k);
    for step in 0..k {
        let mut largest = 0.0f64;
        for row in &rows[step..] {
            for (c, x) in row.iter().enumerate() {
                if !used[c] {
                    largest = largest.max(x.abs());
                }
            }
        }
        if largest < 1e-9 {
            break;
        }
        let Some((r, col)) = (0..n).filter(|&c| !used[c]).find_map(|c| {
            (step..k)
                .find(|&r| rows[r][c].abs() >= 0.5 * largest)
                .map(|r| (r, c))
        }) else {
            break;
        };
        rows.swap(step, r);
        let pv = rows[step][col];
        for x in rows[step].iter_mut() {
            *x /= pv;
        }
        let pivot = rows[step].clone();
        for (other, row) in rows.iter_mut().enumerate() {
            if other != step {
                let f = row[col];
                for (x, pv) in row.iter_mut().zip(&pivot) {
                    *x -= f * pv;
                }
            }
        }
        used[col] = true;
        pivots.push(col);
    }
    // In parameter order of the pivots.
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by_key(|&r| pivots.get(r).copied().unwrap_or(n));
    let rows: Vec<Vec<f64>> = order.into_iter().map(|r| rows[r].clone()).collect();
    rows.into_iter()
        .map(|mut c| {
            for x in c.iter_mut() {
                // Round-off of the decomposition: clean below 1e-9.
                if x.abs() < 1e-9 {
                    *x = 0.0;
                }
            }
            c
        })
        .collect()
}

fn describe(c: &[f64], names: &[String]) -> String {
    let mut out = String::new();
    for (x, name) in c.iter().zip(names) {
        // Below the four printed decimals: left out of the text (kept in the coefficients).
        if x.abs() < 5e-5 {
            continue;
        }
        let sign = if *x < 0.0 { "-" } else { "+" };
        if out.is_empty() {
            if *x < 0.0 {
                out.push('-');
            }
        } else {
            out.push_str(&format!(" {sign} "));
        }
        if (x.abs() - 1.0).abs() > 1e-6 {
            out.push_str(&format!("{:.4} ", x.abs()));
        }
        out.push_str(name);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_diagnosis_names_the_case_it_is() {
        // Each branch of the rule on its own inputs: full rank with the chain alone or with
        // terms; terms undetermined once the chain is (rank at least 7 of more); the gimbal
        // still, one angle still (a span under 1e-6 rad), or neither; a deficient chain with
        // terms is diagnosed by its angles, not as undetermined terms.
        let case = |rank, n, outer, inner| diagnose(rank, n, outer, inner);
        assert_eq!(case(7, 7, 1.0, 1.0), "all seven parameters are observable");
        assert_eq!(case(9, 9, 1.0, 1.0), "all 9 parameters are observable");
        assert!(case(8, 9, 1.0, 1.0).starts_with("some of the optional terms"));
        assert!(case(7, 9, 1.0, 1.0).contains("rank 7 of 9"));
        assert!(case(3, 7, 0.0, 5e-7).starts_with("the gimbal did not move"));
        assert!(case(5, 7, 1.0, 0.0).starts_with("the inner angle did not vary"));
        assert!(case(5, 9, 0.0, 1.0).starts_with("the outer angle did not vary"));
        assert!(case(6, 9, 1.0, 1.0).starts_with("the poses are not diverse enough"));
        assert!(case(6, 7, 1.0, 2e-6).starts_with("the poses are not diverse enough"));
    }

    #[test]
    fn a_combination_reads_as_its_signed_coefficients() {
        // Oracle: the text written by hand. A coefficient of +-1 (within 1e-6) shows its
        // name alone, others four decimals; the first term carries its sign only when
        // negative, the others " + " or " - "; below 5e-5 a term is left out of the text.
        let names: Vec<String> = ["a", "b", "c", "d", "e", "f", "g", "h"]
            .map(String::from)
            .to_vec();
        let text = |c: &[f64]| describe(c, &names);
        assert_eq!(
            text(&[1.0, -1.0, 0.5, -0.25, 4.9e-5, 1.0 + 5e-7, -2.0, -1.0 + 2e-6]),
            "a - b + 0.5000 c - 0.2500 d + f - 2.0000 g - 1.0000 h"
        );
        assert_eq!(text(&[-1.0, 0.0, 1.0]), "-a + c");
        assert_eq!(text(&[0.0, -0.125, -4.9e-5, 3.0]), "-0.1250 b + 3.0000 d");
        assert_eq!(text(&[0.0, 0.75]), "0.7500 b");
        // At exactly 5e-5 a term is kept; nothing above it, nothing at all.
        assert_eq!(text(&[5e-5]), format!("{:.4} a", 5e-5));
        assert_eq!(text(&[4e-5, -4e-5]), "");
    }
}
