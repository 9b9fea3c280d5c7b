//! The statistics of experiments.md: performance with its confidence
//! interval, speedup, cost-aware performance, performance ratios and the
//! summaries over cells. Pure functions of numbers, so that the tests can
//! check them on hand-made results with known answers.

use serde::Serialize;

/// The amortised cost of one robot, in steps, in the cost-aware
/// performance `COST_PER_ROBOT * N + T` (the paper's example).
pub const COST_PER_ROBOT: f64 = 300.0;

/// The 97.5 % quantile of Student's t with 1..=30 degrees of freedom (the
/// two-sided 95 % critical values of every statistics table).
const T975: [f64; 30] = [
    12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281, 2.2010, 2.1788, 2.1604, 2.1448,
    2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860, 2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484,
    2.0452, 2.0423,
];

/// The 97.5 % quantile of the standard normal distribution.
const Z975: f64 = 1.959_963_984_540_054;

/// The 97.5 % quantile of Student's t with `df` degrees of freedom: the
/// table up to 30, beyond it the Cornish-Fisher expansion around the
/// normal quantile (within 1e-4 of the exact value there).
pub fn t975(df: u64) -> f64 {
    match df {
        0 => f64::NAN,
        1..=30 => T975[df as usize - 1],
        _ => {
            let (z, v) = (Z975, df as f64);
            let (z3, z5, z7) = (z.powi(3), z.powi(5), z.powi(7));
            z + (z3 + z) / (4.0 * v)
                + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * v * v)
                + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * v * v * v)
        }
    }
}

/// A mean with its 95 % confidence interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub n: u64,
    pub mean: f64,
    /// Sample standard deviation (0 for a single value).
    pub sd: f64,
    /// Half-width of the 95 % confidence interval of the mean (Student's
    /// t); infinite for a single value.
    pub ci95: f64,
}

impl Estimate {
    /// The estimate of the mean of `values` (at least one).
    pub fn of(values: &[f64]) -> Estimate {
        let n = values.len() as u64;
        assert!(n > 0, "an estimate needs at least one value");
        let mean = values.iter().sum::<f64>() / n as f64;
        if n == 1 {
            return Estimate { n, mean, sd: 0.0, ci95: f64::INFINITY };
        }
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let sd = var.sqrt();
        Estimate { n, mean, sd, ci95: t975(n - 1) * sd / (n as f64).sqrt() }
    }

    /// The mean over several cells taken together, each cell weighing the
    /// same (a stratified mean): its interval combines the cells' own
    /// variances, `sqrt(sum(sd_c^2 / n_c)) / C`, with the smallest cell's
    /// degrees of freedom (a conservative choice).
    pub fn pooled(cells: &[Estimate]) -> Estimate {
        assert!(!cells.is_empty(), "a pooled estimate needs at least one cell");
        let c = cells.len() as f64;
        let mean = cells.iter().map(|e| e.mean).sum::<f64>() / c;
        let n: u64 = cells.iter().map(|e| e.n).sum();
        let min_n = cells.iter().map(|e| e.n).min().unwrap_or(1);
        if min_n < 2 {
            return Estimate { n, mean, sd: f64::NAN, ci95: f64::INFINITY };
        }
        let se = cells.iter().map(|e| e.sd * e.sd / e.n as f64).sum::<f64>().sqrt() / c;
        Estimate { n, mean, sd: f64::NAN, ci95: t975(min_n - 1) * se }
    }
}

/// Speedup `S[i,j] = P[1,j] / (i * P[i,j])`: 1 when `i` robots are exactly
/// `i` times faster than one.
pub fn speedup(p_one: f64, p_team: f64, robots: usize) -> f64 {
    p_one / (robots as f64 * p_team)
}

/// Cost-aware performance of `robots` robots that take `p` steps.
pub fn cost_aware(robots: usize, p: f64) -> f64 {
    COST_PER_ROBOT * robots as f64 + p
}

/// Performance ratio of A vs B, `P_B / P_A`: above 1, A is better.
pub fn ratio(p_a: f64, p_b: f64) -> f64 {
    p_b / p_a
}

/// Average, best (largest) and worst (smallest) of a set of figures.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Summary {
    pub avg: f64,
    pub best: f64,
    pub worst: f64,
}

impl Summary {
    /// `None` for no values.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Summary> {
        let (mut sum, mut n, mut best, mut worst) = (0.0, 0usize, f64::NEG_INFINITY, f64::INFINITY);
        for v in values {
            sum += v;
            n += 1;
            best = best.max(v);
            worst = worst.min(v);
        }
        (n > 0).then(|| Summary { avg: sum / n as f64, best, worst })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn t_quantiles_match_the_tables() {
        assert_eq!(t975(1), 12.7062);
        assert_eq!(t975(29), 2.0452);
        // Beyond the table, the expansion: exact values 2.0211 (40), 2.0003 (60), 1.9799 (120).
        for (df, exact) in [(31, 2.0395), (40, 2.0211), (60, 2.0003), (120, 1.9799), (100_000, 1.9600)] {
            assert!(close(t975(df), exact, 1e-4), "t975({df}) = {} != {exact}", t975(df));
        }
        assert!(t975(0).is_nan());
    }

    #[test]
    fn estimates_have_known_means_and_intervals() {
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, sample sd sqrt(32/7).
        let e = Estimate::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!((e.n, e.mean), (8, 5.0));
        assert!(close(e.sd, (32.0f64 / 7.0).sqrt(), 1e-12));
        assert!(close(e.ci95, 2.3646 * (32.0f64 / 7.0).sqrt() / 8f64.sqrt(), 1e-12));
        // Identical values: no spread, no interval.
        let flat = Estimate::of(&[8000.0; 30]);
        assert_eq!((flat.mean, flat.sd, flat.ci95), (8000.0, 0.0, 0.0));
        let one = Estimate::of(&[3.0]);
        assert_eq!(one.mean, 3.0);
        assert!(one.ci95.is_infinite());
    }

    #[test]
    fn pooled_estimates_weigh_cells_equally() {
        let a = Estimate::of(&[10.0, 12.0, 14.0]); // mean 12, sd 2
        let b = Estimate::of(&[1.0, 2.0, 3.0, 4.0, 5.0]); // mean 3, sd sqrt(2.5)
        let p = Estimate::pooled(&[a, b]);
        assert_eq!(p.mean, 7.5);
        assert_eq!(p.n, 8);
        let se = (4.0 / 3.0 + 2.5 / 5.0f64).sqrt() / 2.0;
        assert!(close(p.ci95, 4.3027 * se, 1e-12), "{}", p.ci95);
    }

    #[test]
    fn speedup_cost_and_ratio_follow_their_definitions() {
        // One robot takes 1000 steps, four take 250: exactly linear.
        assert_eq!(speedup(1000.0, 250.0, 4), 1.0);
        // Four robots taking 200 steps are superlinear, 500 sublinear.
        assert_eq!(speedup(1000.0, 200.0, 4), 1.25);
        assert_eq!(speedup(1000.0, 500.0, 4), 0.5);
        // The factor i is there: without it these would be 4 and 2.
        assert_eq!(speedup(1000.0, 500.0, 2), 1.0);
        assert_eq!(cost_aware(3, 1000.0), 1900.0);
        // Goal takes 800 steps where none takes 1000: goal vs none is
        // 1.25, an improvement of 25 %; none vs goal is 0.8.
        assert_eq!(ratio(800.0, 1000.0), 1.25);
        assert_eq!(ratio(1000.0, 800.0), 0.8);
    }

    #[test]
    fn summaries_give_average_best_and_worst() {
        let s = Summary::of([0.25, -0.5, 0.1, 0.55]).unwrap();
        assert!(close(s.avg, 0.1, 1e-12));
        assert_eq!((s.best, s.worst), (0.55, -0.5));
        assert_eq!(Summary::of([]), None);
    }
}
