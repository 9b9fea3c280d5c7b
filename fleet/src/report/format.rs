//! How the report writes numbers.

use super::stats::Estimate;

/// `P` as the tables give it: mean ± the 95 % interval, and the share of
/// runs timed out if any.
pub(crate) fn p_text(p: &Estimate, timeouts: f64) -> String {
    let t = if timeouts > 0.0 { format!(" ({} t/o)", pct0(timeouts)) } else { String::new() };
    format!("{:.0} ± {}{t}", p.mean, finite(p.ci95, 0))
}

pub(crate) fn finite(v: f64, digits: usize) -> String {
    if v.is_finite() { format!("{v:.digits$}") } else { "inf".into() }
}

/// An improvement as a signed percentage (no sign where it rounds to 0).
pub(crate) fn pct(v: f64) -> String {
    let x = (v * 1000.0).round() / 10.0;
    if x == 0.0 { "0.0 %".into() } else { format!("{x:+.1} %") }
}

/// A published improvement, printed in whole percent as the paper does.
pub(crate) fn pct_whole(v: f64) -> String {
    let x = (v * 100.0).round();
    if x == 0.0 { "0 %".into() } else { format!("{x:+.0} %") }
}

/// A share as a percentage: one decimal below 10 % (so that one timeout
/// in a thousand runs does not print as 0 %), whole percent above.
pub(crate) fn pct0(v: f64) -> String {
    if v > 0.0 && v < 0.1 { format!("{:.1} %", v * 100.0) } else { format!("{:.0} %", v * 100.0) }
}

/// A factor's value as it was given (the grid's values are f32).
pub(crate) fn value(v: f64) -> String {
    (v as f32).to_string()
}

/// `n` with a comma every three digits, as the report writes counts: 109,620.
pub fn thousands(n: usize) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, ch) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(ch);
    }
    out
}
