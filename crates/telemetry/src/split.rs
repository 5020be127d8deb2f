//! Splitting a telemetry file into training and held-out rows: what `boresight split` runs.
//!
//! The split works on the file's lines, so that both parts are telemetry files in the same
//! format and bytes: every comment line (`#`), blank line and the header go to both parts, and
//! each data row goes to exactly one, in the original order.
//!
//! - [`SplitRule::Random`]: row `k` (0-based, counting data rows only) is held out when the
//!   `k`-th draw `u` of ChaCha8 seeded by the seed (`u` uniform in `[0, 1)`) is below the
//!   fraction, so the held-out count is binomial(rows, fraction), and the same seed gives the
//!   same split.
//! - [`SplitRule::ByTime`]: the rows whose `time_s` is at or after the time quantile are held
//!   out: with `n` rows and `h = round(fraction * n)`, the split time is the `(n - h)`-th
//!   smallest `time_s` (0-based), so the last `h` rows in time are held out (more when times
//!   tie at the split).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How to choose the held-out rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SplitRule {
    /// Each row independently, with probability `holdout_fraction`, from the seed.
    Random {
        /// Probability that a row is held out, in `[0, 1]`.
        holdout_fraction: f64,
        /// Seed of the ChaCha8 stream.
        seed: u64,
    },
    /// The latest rows in time: the fraction `holdout_fraction` of the rows.
    ByTime {
        /// Fraction of the rows held out, in `[0, 1]`.
        holdout_fraction: f64,
    },
}

/// The two parts of a split telemetry file.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    /// The training file's text.
    pub train: String,
    /// The held-out file's text.
    pub holdout: String,
    /// Data rows in the training part.
    pub train_rows: usize,
    /// Data rows in the held-out part.
    pub holdout_rows: usize,
    /// For [`SplitRule::ByTime`], the split time (held out: `time_s >=` it); `None` when no row
    /// is held out.
    pub split_time_s: Option<f64>,
}

/// Why a telemetry file could not be split.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SplitError {
    /// The fraction is not in `[0, 1]`.
    #[error("holdout fraction {0}: expected a number from 0 to 1")]
    Fraction(f64),
    /// The file has no header line.
    #[error("{source_name}: no header line (expected `time_s,frame_id,...` after the comments)")]
    NoHeader {
        /// The file.
        source_name: String,
    },
    /// The header has no `time_s` column (for a split by time).
    #[error("{source_name}:{line}: the header has no `time_s` column, which a split by time needs")]
    NoTimeColumn {
        /// The file.
        source_name: String,
        /// The header's line.
        line: usize,
    },
    /// A row's `time_s` is not a finite number.
    #[error("{source_name}:{line}: column `time_s`: value `{value}`: expected a finite number")]
    BadTime {
        /// The file.
        source_name: String,
        /// 1-based line.
        line: usize,
        /// The value as written.
        value: String,
    },
}

/// A line that both parts get: a comment or a blank line.
fn is_shared(line: &str) -> bool {
    let t = line.trim();
    t.is_empty() || t.starts_with('#')
}

/// Splits the telemetry text `text` (named `source_name` in errors) by `rule`.
pub fn split_telemetry(
    text: &str,
    source_name: &str,
    rule: SplitRule,
) -> Result<Split, SplitError> {
    let fraction = match rule {
        SplitRule::Random {
            holdout_fraction, ..
        }
        | SplitRule::ByTime { holdout_fraction } => holdout_fraction,
    };
    if !(0.0..=1.0).contains(&fraction) {
        return Err(SplitError::Fraction(fraction));
    }
    // Lines with their ends, so that both parts keep the file's bytes.
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    let header = lines
        .iter()
        .position(|l| !is_shared(l))
        .ok_or_else(|| SplitError::NoHeader {
            source_name: source_name.to_owned(),
        })?;
    let rows: Vec<usize> = (header + 1..lines.len())
        .filter(|&i| !is_shared(lines[i]))
        .collect();
    let (held, split_time_s) = match rule {
        SplitRule::Random { seed, .. } => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let held: Vec<bool> = rows
                .iter()
                .map(|_| rng.random::<f64>() < fraction)
                .collect();
            (held, None)
        }
        SplitRule::ByTime { .. } => by_time(&lines, header, &rows, fraction, source_name)?,
    };
    let mut out = Split {
        train: String::with_capacity(text.len()),
        holdout: String::with_capacity(text.len() / 4),
        train_rows: 0,
        holdout_rows: 0,
        split_time_s,
    };
    let mut next_row = 0;
    for (i, line) in lines.iter().enumerate() {
        if rows.get(next_row) == Some(&i) {
            if held[next_row] {
                out.holdout.push_str(line);
                out.holdout_rows += 1;
            } else {
                out.train.push_str(line);
                out.train_rows += 1;
            }
            next_row += 1;
        } else {
            out.train.push_str(line);
            out.holdout.push_str(line);
        }
    }
    Ok(out)
}

/// Which rows a split by time holds out, and the split time.
fn by_time(
    lines: &[&str],
    header: usize,
    rows: &[usize],
    fraction: f64,
    source_name: &str,
) -> Result<(Vec<bool>, Option<f64>), SplitError> {
    let column = lines[header]
        .trim_end()
        .split(',')
        .position(|c| c.trim() == "time_s")
        .ok_or_else(|| SplitError::NoTimeColumn {
            source_name: source_name.to_owned(),
            line: header + 1,
        })?;
    let mut times = Vec::with_capacity(rows.len());
    for &i in rows {
        let cell = lines[i]
            .trim_end()
            .split(',')
            .nth(column)
            .unwrap_or("")
            .trim();
        match cell.parse::<f64>() {
            Ok(t) if t.is_finite() => times.push(t),
            _ => {
                return Err(SplitError::BadTime {
                    source_name: source_name.to_owned(),
                    line: i + 1,
                    value: cell.to_owned(),
                });
            }
        }
    }
    let n = times.len();
    let held_count = ((fraction * n as f64).round() as usize).min(n);
    if held_count == 0 {
        return Ok((vec![false; n], None));
    }
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let split = sorted[n - held_count];
    Ok((times.iter().map(|&t| t >= split).collect(), Some(split)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A telemetry-like file: comments, header, rows with shuffled times, a comment between
    /// rows, a blank line, and no new line at the end.
    fn file(rows: usize) -> String {
        let mut t = String::from("# a comment\n# another\ntime_s,frame_id,x\n");
        for k in 0..rows {
            // Times out of order (a permutation of 0..rows, 7919 being prime).
            let time = (k * 7919) % rows;
            t.push_str(&format!("{time}.5,{k},{}\n", k * 3));
            if k == rows / 2 {
                t.push_str("# half way\n\n");
            }
        }
        t.pop();
        t
    }

    fn data_rows(text: &str) -> Vec<&str> {
        text.lines().skip(3).filter(|l| !is_shared(l)).collect()
    }

    #[test]
    fn every_row_goes_to_exactly_one_part_in_order_with_the_shared_lines_in_both() {
        let text = file(500);
        for rule in [
            SplitRule::Random {
                holdout_fraction: 0.2,
                seed: 7,
            },
            SplitRule::ByTime {
                holdout_fraction: 0.3,
            },
        ] {
            let s = split_telemetry(&text, "t.csv", rule).unwrap();
            let (train, hold) = (data_rows(&s.train), data_rows(&s.holdout));
            assert_eq!((train.len(), hold.len()), (s.train_rows, s.holdout_rows));
            assert_eq!(train.len() + hold.len(), 500, "{rule:?}");
            // Oracle: merging the two parts by frame id gives the original rows in order.
            let id = |l: &str| l.split(',').nth(1).unwrap().parse::<usize>().unwrap();
            let mut merged: Vec<&str> = train.iter().chain(&hold).copied().collect();
            merged.sort_by_key(|l| id(l));
            assert_eq!(merged, data_rows(&text), "{rule:?}");
            for part in [&train, &hold] {
                assert!(part.windows(2).all(|w| id(w[0]) < id(w[1])), "order");
            }
            for shared in ["# a comment\n", "time_s,frame_id,x\n", "# half way\n\n"] {
                assert!(
                    s.train.contains(shared) && s.holdout.contains(shared),
                    "{shared:?}"
                );
            }
            // Every byte of the input is in one part or (shared lines) both.
            let shared: usize = text
                .split_inclusive('\n')
                .filter(|l| is_shared(l) || l.starts_with("time_s"))
                .map(str::len)
                .sum();
            assert_eq!(s.train.len() + s.holdout.len(), text.len() + shared);
        }
    }

    #[test]
    fn a_random_split_is_the_seed_s_and_about_the_fraction() {
        let text = file(10_000);
        let rule = |seed| SplitRule::Random {
            holdout_fraction: 0.2,
            seed,
        };
        let a = split_telemetry(&text, "t.csv", rule(1)).unwrap();
        assert_eq!(a, split_telemetry(&text, "t.csv", rule(1)).unwrap());
        assert_ne!(
            a.holdout,
            split_telemetry(&text, "t.csv", rule(2)).unwrap().holdout
        );
        // Binomial(10000, 0.2): sd = sqrt(10000 * 0.2 * 0.8) = 40; within 5 sd (200), which
        // a fair coin misses with probability below 1e-6.
        assert!(
            (a.holdout_rows as f64 - 2000.0).abs() < 200.0,
            "{}",
            a.holdout_rows
        );
        // The edges: nothing, everything.
        let none = split_telemetry(
            &text,
            "t.csv",
            SplitRule::Random {
                holdout_fraction: 0.0,
                seed: 1,
            },
        )
        .unwrap();
        assert_eq!((none.train_rows, none.holdout_rows), (10_000, 0));
        let all = split_telemetry(
            &text,
            "t.csv",
            SplitRule::Random {
                holdout_fraction: 1.0,
                seed: 1,
            },
        )
        .unwrap();
        assert_eq!((all.train_rows, all.holdout_rows), (0, 10_000));
    }

    #[test]
    fn a_split_by_time_holds_out_the_latest_rows() {
        let text = file(1000);
        let s = split_telemetry(
            &text,
            "t.csv",
            SplitRule::ByTime {
                holdout_fraction: 0.25,
            },
        )
        .unwrap();
        // Times are a permutation of 0.5 .. 999.5: the latest 250 are >= 750.5.
        assert_eq!(s.holdout_rows, 250);
        assert_eq!(s.split_time_s, Some(750.5));
        let time = |l: &str| l.split(',').next().unwrap().parse::<f64>().unwrap();
        // Brute force: every held-out time is after every training time.
        let max_train = data_rows(&s.train)
            .iter()
            .map(|l| time(l))
            .fold(f64::MIN, f64::max);
        let min_hold = data_rows(&s.holdout)
            .iter()
            .map(|l| time(l))
            .fold(f64::MAX, f64::min);
        assert!(max_train < min_hold, "{max_train} {min_hold}");
    }

    #[test]
    fn bad_input_is_an_error_naming_file_line_and_column() {
        let rule = SplitRule::ByTime {
            holdout_fraction: 0.5,
        };
        let e = split_telemetry("# only comments\n", "t.csv", rule).unwrap_err();
        assert!(matches!(e, SplitError::NoHeader { .. }), "{e}");
        let e = split_telemetry("a,b\n1,2\n", "t.csv", rule).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.csv:1: the header has no `time_s` column, which a split by time needs"
        );
        let e = split_telemetry("time_s,b\n1,2\nsoon,3\n", "t.csv", rule).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.csv:3: column `time_s`: value `soon`: expected a finite number"
        );
        let e = split_telemetry(
            "time_s\n1\n",
            "t.csv",
            SplitRule::Random {
                holdout_fraction: 1.5,
                seed: 0,
            },
        )
        .unwrap_err();
        assert!(matches!(e, SplitError::Fraction(_)), "{e}");
        assert!(
            split_telemetry(
                "time_s\n1\n",
                "t.csv",
                SplitRule::ByTime {
                    holdout_fraction: f64::NAN
                }
            )
            .is_err()
        );
    }
}
