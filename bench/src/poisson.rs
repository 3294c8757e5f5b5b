//! The exact (Garwood) 95 % interval of a Poisson count: how far a forecast from a handful of
//! late periods can be trusted (docs/timing.md, "Whose miss").

/// z of the two-sided 95 % interval.
const Z_975: f64 = 1.959_963_984_540_054;
/// Counts above this use the Wilson–Hilferty approximation (relative error below 1e-4 there).
const EXACT_UP_TO: u64 = 200;

/// The 95 % interval of the mean of a Poisson count `k`: λ_L with P(X ≥ k) = 2.5 % and λ_U
/// with P(X ≤ k) = 2.5 %, i.e. χ²(0.025; 2k)/2 and χ²(0.975; 2k + 2)/2.
pub fn interval95(k: u64) -> (f64, f64) {
    if k > EXACT_UP_TO {
        let chi2 = |p_z: f64, dof: f64| {
            let a = 2.0 / (9.0 * dof);
            dof * (1.0 - a + p_z * a.sqrt()).powi(3)
        };
        let dof = 2.0 * k as f64;
        return (chi2(-Z_975, dof) / 2.0, chi2(Z_975, dof + 2.0) / 2.0);
    }
    let low = match k {
        0 => 0.0,
        _ => solve(|lambda| cdf(k - 1, lambda) - 0.975),
    };
    (low, solve(|lambda| cdf(k, lambda) - 0.025))
}

/// P(X ≤ k) for X ~ Poisson(λ), summed in log space (no underflow at large λ).
fn cdf(k: u64, lambda: f64) -> f64 {
    let ln_lambda = lambda.ln();
    let mut ln_fact = 0.0;
    let mut sum = 0.0;
    for i in 0..=k {
        if i > 0 {
            ln_fact += (i as f64).ln();
        }
        sum += (-lambda + i as f64 * ln_lambda - ln_fact).exp();
    }
    sum.min(1.0)
}

/// The root of `f`, decreasing in λ, by bisection on (0, 1000].
fn solve(f: impl Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (0.0_f64, 1000.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        match f(mid) > 0.0 {
            true => lo = mid,
            false => hi = mid,
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// scipy 1.x: `chi2.ppf(0.025, 2k)/2` and `chi2.ppf(0.975, 2k+2)/2`.
    #[test]
    fn the_interval_matches_the_chi_square_quantiles() {
        let table = [
            (0, 0.0, 3.688_879_454_113_935_4),
            (1, 0.025_317_807_984_289_876, 5.571_643_390_938_898),
            (5, 1.623_486_390_118_420_7, 11.668_332_079_322_67),
            (14, 7.653_930_276_300_595, 23.489_621_121_835_576),
            (200, 173.240_882_681_457_32, 229.721_981_665_449_87),
            (201, 174.171_645_399_195_54, 230.791_050_158_865_63),
            (1000, 938.973_018_407_695_2, 1_063.952_136_016_302),
            (5000, 4_862.359_188_694_899, 5_140.548_948_535_004_5),
        ];
        for (k, low, high) in table {
            let (l, h) = interval95(k);
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-4 * b.max(1.0);
            assert!(close(l, low) && close(h, high), "k = {k}: ({l}, {h})");
        }
    }
}
