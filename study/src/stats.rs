//! Means and 95% confidence intervals over trials (Student's t), and the
//! tests the report's verdicts rest on: Welch's t-test, a paired t-test,
//! two one-sided tests (TOST) for equivalence and non-inferiority, the slope
//! of a least-squares line, and Holm–Bonferroni over a family of p-values.
//! Distributions from `statrs`.

use statrs::distribution::{ContinuousCDF, StudentsT};

#[derive(Clone, Copy, Debug, PartialEq, Default)]
/// A mean with its 95% confidence interval.
pub struct Estimate {
    /// Sample size.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Half-width of the 95% confidence interval of the mean (0 for n < 2).
    pub ci: f64,
}

impl Estimate {
    /// Lower end of the interval.
    pub fn lo(&self) -> f64 {
        self.mean - self.ci
    }
    /// Upper end of the interval.
    pub fn hi(&self) -> f64 {
        self.mean + self.ci
    }
}

/// Mean and 95% CI (Student's t) of `xs`.
pub fn estimate(xs: &[f64]) -> Estimate {
    let n = xs.len();
    if n == 0 {
        return Estimate::default();
    }
    let mean = xs.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return Estimate { n, mean, ci: 0.0 };
    }
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    // The exact quantile: a table rounded to three places, or 1.96 past 30
    // degrees of freedom, misses SciPy's by up to 3 % (stats_reference.json).
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64).map_or(f64::NAN, |d| d.inverse_cdf(0.975));
    Estimate { n, mean, ci: t * (var / n as f64).sqrt() }
}

/// Least-squares fit y = a + b x and its R².
pub fn linear_fit(x: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let syy: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    let b = if sxx == 0.0 { 0.0 } else { sxy / sxx };
    let r2 = if sxx == 0.0 || syy == 0.0 { 0.0 } else { sxy * sxy / (sxx * syy) };
    (my - b * mx, b, r2)
}

/// The upper tail P(T > t) of Student's t with `df` degrees of freedom.
fn upper(t: f64, df: f64) -> f64 {
    if t.is_nan() {
        return 1.0;
    }
    if t == f64::INFINITY {
        return 0.0;
    }
    if t == f64::NEG_INFINITY {
        return 1.0;
    }
    match StudentsT::new(0.0, 1.0, df.max(1.0)) {
        Ok(d) => 1.0 - d.cdf(t),
        Err(_) => 1.0,
    }
}

/// Trials needed for a one-sided t-test at level `alpha` to reach `power`
/// when the true effect is `effect` and one trial's spread gives standard
/// error `se` with `n` trials (so the spread of one is `se · √n`): the
/// least n with P(T_{n-1} > t_{1-α} - effect/(s/√n)) ≥ power, searched up
/// to 100 000. None when the effect is not in the tested direction.
pub fn trials_for_power(effect: f64, se: f64, n: f64, alpha: f64, power: f64) -> Option<u64> {
    if effect.is_nan() || effect <= 0.0 || se.is_nan() || se < 0.0 || n < 2.0 {
        return None;
    }
    if se == 0.0 {
        return Some(2);
    }
    let sd = se * n.sqrt();
    let reaches = |m: u64| {
        let df = m as f64 - 1.0;
        let Ok(t) = StudentsT::new(0.0, 1.0, df) else { return false };
        let crit = t.inverse_cdf(1.0 - alpha);
        // The power of the shifted (non-central, approximated) statistic.
        1.0 - t.cdf(crit - effect / (sd / (m as f64).sqrt())) >= power
    };
    let (mut lo, mut hi) = (2u64, 2u64);
    while !reaches(hi) {
        if hi >= 100_000 {
            return None;
        }
        lo = hi;
        hi = (hi * 2).min(100_000);
    }
    while lo < hi {
        let mid = (lo + hi) / 2;
        if reaches(mid) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    Some(hi)
}

fn mean_var(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = if xs.len() < 2 { 0.0 } else { xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) };
    (m, v)
}

/// A t statistic for a difference `d` with standard error `se`: +-inf when
/// the samples have no spread (a difference measured exactly), 0/0 as none.
fn t_of(d: f64, se: f64) -> f64 {
    if se > 0.0 {
        d / se
    } else if d == 0.0 {
        f64::NAN
    } else {
        d.signum() * f64::INFINITY
    }
}

/// The difference of two means, its standard error and Welch's degrees of freedom.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Diff {
    /// mean(a) - mean(b).
    pub d: f64,
    /// Its standard error.
    pub se: f64,
    /// Degrees of freedom.
    pub df: f64,
}

impl Diff {
    /// Welch: two independent samples of unequal variances.
    pub fn welch(a: &[f64], b: &[f64]) -> Option<Diff> {
        if a.len() < 2 || b.len() < 2 {
            return None;
        }
        let ((ma, va), (mb, vb)) = (mean_var(a), mean_var(b));
        let (qa, qb) = (va / a.len() as f64, vb / b.len() as f64);
        let se = (qa + qb).sqrt();
        let df = if qa + qb > 0.0 {
            (qa + qb).powi(2) / (qa * qa / (a.len() as f64 - 1.0) + qb * qb / (b.len() as f64 - 1.0))
        } else {
            (a.len() + b.len() - 2) as f64
        };
        Some(Diff { d: ma - mb, se, df })
    }

    /// Paired: a and b measured on the same trials (same seeds), in order.
    pub fn paired(a: &[f64], b: &[f64]) -> Option<Diff> {
        if a.len() != b.len() || a.len() < 2 {
            return None;
        }
        let ds: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
        Diff::one_sample(&ds, 0.0)
    }

    /// One sample against a fixed value.
    pub fn one_sample(xs: &[f64], mu: f64) -> Option<Diff> {
        if xs.len() < 2 {
            return None;
        }
        let (m, v) = mean_var(xs);
        Some(Diff { d: m - mu, se: (v / xs.len() as f64).sqrt(), df: xs.len() as f64 - 1.0 })
    }

    /// Two ordered distributions given as counts per category (robots at
    /// knowledge level 0, 1, ...): the Mann–Whitney probability that a
    /// draw from `a` is above one from `b` (ties count half), less 0.5, with
    /// its standard error under no difference (ties corrected; normal).
    pub fn rank_sum_counts(a: &[f64], b: &[f64]) -> Option<Diff> {
        let (na, nb): (f64, f64) = (a.iter().sum(), b.iter().sum());
        if a.len() != b.len() || na < 2.0 || nb < 2.0 {
            return None;
        }
        let (mut below, mut auc) = (0.0, 0.0);
        for (x, y) in a.iter().zip(b) {
            auc += x * (below + 0.5 * y);
            below += y;
        }
        let n = na + nb;
        let ties: f64 = a.iter().zip(b).map(|(x, y)| (x + y).powi(3) - (x + y)).sum();
        let var = na * nb / 12.0 * ((n + 1.0) - ties / (n * (n - 1.0)));
        // The normal approximation (infinite degrees of freedom), as SciPy's asymptotic test.
        Some(Diff { d: auc / (na * nb) - 0.5, se: var.max(0.0).sqrt() / (na * nb), df: f64::INFINITY })
    }

    /// Two-sided p of "no difference".
    pub fn p_two_sided(&self) -> f64 {
        let t = t_of(self.d, self.se);
        if t.is_nan() {
            return 1.0;
        }
        (2.0 * upper(t.abs(), self.df)).min(1.0)
    }

    /// One-sided p of "the difference is at most -margin" (non-inferiority:
    /// small p means a is not below b by `margin` or more).
    pub fn p_not_below(&self, margin: f64) -> f64 {
        upper(t_of(self.d + margin, self.se), self.df)
    }

    /// One-sided p that the difference is above 0.
    pub fn p_greater(&self) -> f64 {
        upper(t_of(self.d, self.se), self.df)
    }

    /// One-sided p that the difference is below 0.
    pub fn p_less(&self) -> f64 {
        upper(t_of(-self.d, self.se), self.df)
    }

    /// One-sided p that the difference is below -margin (inferior by more than the margin).
    pub fn p_inferior(&self, margin: f64) -> f64 {
        upper(t_of(-margin - self.d, self.se), self.df)
    }

    /// p that the difference lies outside ±margin: the smaller one-sided p
    /// (above +margin, below -margin), doubled for the two sides.
    pub fn p_beyond(&self, margin: f64) -> f64 {
        let above = upper(t_of(self.d - margin, self.se), self.df);
        let below = upper(t_of(-margin - self.d, self.se), self.df);
        (2.0 * above.min(below)).min(1.0)
    }

    /// TOST p of "the difference lies outside ±margin" (small p: equivalent).
    pub fn p_equivalent(&self, margin: f64) -> f64 {
        let lower = upper(t_of(self.d + margin, self.se), self.df);
        let higher = upper(t_of(margin - self.d, self.se), self.df);
        lower.max(higher)
    }
}

/// Slope of y on x fitted to every (x, y) point, and the two-sided p that it is 0.
pub fn slope_test(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = x.len();
    if n < 3 || y.len() != n {
        return None;
    }
    let (a, b, _) = linear_fit(x, y);
    let mx = x.iter().sum::<f64>() / n as f64;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    if sxx == 0.0 {
        return None;
    }
    let sse: f64 = x.iter().zip(y).map(|(u, v)| (v - a - b * u).powi(2)).sum();
    let se = (sse / (n - 2) as f64 / sxx).sqrt();
    Some((b, Diff { d: b, se, df: (n - 2) as f64 }.p_two_sided()))
}

/// Ranks of `xs` from 1, ties given their mean rank.
fn ranks(xs: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..xs.len()).collect();
    order.sort_by(|a, b| xs[*a].total_cmp(&xs[*b]));
    let mut r = vec![0.0; xs.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && xs[order[j + 1]] == xs[order[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for k in &order[i..=j] {
            r[*k] = mean;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation of y with x over every pair, with one-sided
/// p-values for a positive and for a negative association (t approximation,
/// n - 2 degrees of freedom): `(rho, p_rising, p_falling)`.
pub fn spearman(x: &[f64], y: &[f64]) -> Option<(f64, f64, f64)> {
    let n = x.len();
    if n < 3 || y.len() != n {
        return None;
    }
    let (rx, ry) = (ranks(x), ranks(y));
    let (_, _, r2) = linear_fit(&rx, &ry);
    let mx = rx.iter().sum::<f64>() / n as f64;
    let my = ry.iter().sum::<f64>() / n as f64;
    let sxy: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - mx) * (b - my)).sum();
    let rho = sxy.signum() * r2.sqrt();
    if r2 == 0.0 && sxy == 0.0 {
        return Some((0.0, 0.5, 0.5));
    }
    let df = (n - 2) as f64;
    let t = if rho.abs() >= 1.0 { rho.signum() * f64::INFINITY } else { rho * (df / (1.0 - rho * rho)).sqrt() };
    Some((rho, upper(t, df), upper(-t, df)))
}

/// The lack-of-fit F test of a straight line through (x, y) with replicates
/// at each x: the spread of the group means about the line against the
/// spread within groups. Returns `(F, p)`; a small p rejects a line. Needs at
/// least 3 distinct x and more points than groups.
pub fn lack_of_fit(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    use statrs::distribution::FisherSnedecor;
    let n = x.len();
    if y.len() != n {
        return None;
    }
    let mut groups: Vec<(f64, Vec<f64>)> = Vec::new();
    for (a, b) in x.iter().zip(y) {
        match groups.iter_mut().find(|g| g.0 == *a) {
            Some(g) => g.1.push(*b),
            None => groups.push((*a, vec![*b])),
        }
    }
    let g = groups.len();
    if g < 3 || n <= g {
        return None;
    }
    let (a, b, _) = linear_fit(x, y);
    let sse: f64 = x.iter().zip(y).map(|(u, v)| (v - a - b * u).powi(2)).sum();
    let sspe: f64 = groups.iter().map(|(_, v)| mean_var(v).1 * (v.len() as f64 - 1.0)).sum();
    let sslf = (sse - sspe).max(0.0);
    let (df_lf, df_pe) = ((g - 2) as f64, (n - g) as f64);
    if sspe <= 0.0 {
        return Some(if sslf > 0.0 { (f64::INFINITY, 0.0) } else { (0.0, 1.0) });
    }
    let f = (sslf / df_lf) / (sspe / df_pe);
    let p = FisherSnedecor::new(df_lf, df_pe).map_or(1.0, |d| 1.0 - d.cdf(f));
    Some((f, p))
}

/// Holm–Bonferroni: adjusted p-values, in the input order, controlling the
/// family-wise error over all of them.
pub fn holm(ps: &[f64]) -> Vec<f64> {
    let m = ps.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|a, b| ps[*a].total_cmp(&ps[*b]));
    let mut adj = vec![1.0; m];
    let mut running = 0.0f64;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * ps[i]).min(1.0));
        adj[i] = running;
    }
    adj
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// Relative (or, near zero, absolute) closeness.
    fn close(got: f64, want: f64, tol: f64) -> bool {
        (got - want).abs() <= tol * want.abs().max(1e-12) || (got - want).abs() < 1e-15
    }

    fn floats(v: &Value) -> Vec<f64> {
        v.as_array().into_iter().flatten().filter_map(Value::as_f64).collect()
    }

    fn num(v: &Value, key: &str) -> f64 {
        v[key].as_f64().unwrap_or(f64::NAN)
    }

    /// Every case of `stats_reference.json`, computed by SciPy and statsmodels
    /// (`scripts/stats-reference.py` says how), against this module.
    #[test]
    fn every_test_matches_its_scipy_or_statsmodels_reference() {
        let doc: Value = serde_json::from_str(include_str!("stats_reference.json")).unwrap();
        let mut seen = std::collections::BTreeSet::new();
        for c in doc["cases"].as_array().unwrap() {
            let (test, i, e) = (c["test"].as_str().unwrap(), &c["inputs"], &c["expect"]);
            let check = |what: &str, got: f64, tol: f64| {
                let want = num(e, what);
                assert!(close(got, want, tol), "{test} {what}: {got} against the reference {want} ({})", c["how"]);
            };
            seen.insert(test);
            match test {
                "estimate" => {
                    let est = estimate(&floats(&i["xs"]));
                    check("mean", est.mean, 1e-12);
                    check("ci", est.ci, 1e-9);
                }
                "welch" => {
                    let d = Diff::welch(&floats(&i["a"]), &floats(&i["b"])).unwrap();
                    let m = num(i, "margin");
                    check("t", d.d / d.se, 1e-9);
                    check("df", d.df, 1e-9);
                    check("p", d.p_two_sided(), 1e-7);
                    check("p_greater", d.p_greater(), 1e-7);
                    check("p_not_below", d.p_not_below(m), 1e-7);
                    check("p_equivalent", d.p_equivalent(m), 1e-7);
                }
                "paired" => {
                    let d = Diff::paired(&floats(&i["a"]), &floats(&i["b"])).unwrap();
                    check("t", d.d / d.se, 1e-9);
                    check("df", d.df, 1e-12);
                    check("p", d.p_two_sided(), 1e-7);
                    check("p_less", d.p_less(), 1e-7);
                }
                "one_sample" => {
                    let d = Diff::one_sample(&floats(&i["xs"]), num(i, "mu")).unwrap();
                    check("t", d.d / d.se, 1e-9);
                    check("df", d.df, 1e-12);
                    check("p", d.p_two_sided(), 1e-7);
                }
                "rank_sum_counts" => {
                    let d = Diff::rank_sum_counts(&floats(&i["a"]), &floats(&i["b"])).unwrap();
                    check("d", d.d, 1e-12);
                    // The standard error with its tie correction, through z.
                    check("z", d.d / d.se, 1e-7);
                    check("p", d.p_two_sided(), 1e-7);
                }
                "spearman" => {
                    let (rho, up, down) = spearman(&floats(&i["x"]), &floats(&i["y"])).unwrap();
                    check("rho", rho, 1e-12);
                    check("p_rising", up, 1e-7);
                    check("p_falling", down, 1e-7);
                }
                "slope_test" => {
                    let (b, p) = slope_test(&floats(&i["x"]), &floats(&i["y"])).unwrap();
                    check("slope", b, 1e-12);
                    check("p", p, 1e-7);
                }
                "lack_of_fit" => {
                    let (f, p) = lack_of_fit(&floats(&i["x"]), &floats(&i["y"])).unwrap();
                    check("f", f, 1e-9);
                    check("p", p, 1e-7);
                }
                "holm" => {
                    let (got, want) = (holm(&floats(&i["ps"])), floats(&e["adjusted"]));
                    assert_eq!(got.len(), want.len());
                    for (g, w) in got.iter().zip(&want) {
                        assert!(close(*g, *w, 1e-12), "holm: {got:?} against the reference {want:?}");
                    }
                }
                "trials_for_power" => {
                    let n: f64 = 10.0;
                    let se = num(i, "sd") / n.sqrt();
                    let got = trials_for_power(num(i, "effect"), se, n, num(i, "alpha"), num(i, "power")).unwrap();
                    // A shifted central t stands in for the non-central one:
                    // it may ask for a trial more than the exact answer, never fewer.
                    let want = e["trials"].as_u64().unwrap();
                    assert!(got == want || got == want + 1, "{test}: {got} trials against the reference {want}");
                }
                other => panic!("a reference case for a test stats.rs does not offer: {other}"),
            }
        }
        let offered = [
            "estimate",
            "welch",
            "paired",
            "one_sample",
            "rank_sum_counts",
            "spearman",
            "slope_test",
            "lack_of_fit",
            "holm",
            "trials_for_power",
        ];
        for t in offered {
            assert!(seen.contains(t), "no reference case for {t}");
        }
    }

    #[test]
    fn trials_for_power_match_the_textbook_normal_figure() {
        // d = 0.5 sd, one-sided α = 0.05, power 0.8: (1.645 + 0.842)² / 0.25 = 24.7 by the
        // normal formula; the t distribution asks for a trial or two more.
        let n: f64 = 10.0;
        let se = 1.0 / n.sqrt();
        let need = trials_for_power(0.5, se, n, 0.05, 0.8).unwrap();
        assert!((25..=28).contains(&need), "{need}");
        assert!(trials_for_power(0.25, se, n, 0.05, 0.8).unwrap() > 3 * need, "a quarter of the effect needs ~4x");
        assert_eq!(trials_for_power(-0.5, se, n, 0.05, 0.8), None, "the effect the other way");
        assert!(trials_for_power(0.5, se, n, 0.005, 0.8).unwrap() > need, "a stricter level needs more");
    }

    #[test]
    fn lack_of_fit_rejects_a_curve_and_keeps_a_line() {
        // y = x² at x = 1..4, three replicates each with ±0.1 noise: no line fits the means.
        let noise = [-0.1, 0.0, 0.1];
        let (mut x, mut yq, mut yl) = (vec![], vec![], vec![]);
        for xi in 1..=4 {
            for e in noise {
                x.push(xi as f64);
                yq.push((xi * xi) as f64 + e);
                yl.push(2.0 * xi as f64 + 1.0 + e);
            }
        }
        let (f, p) = lack_of_fit(&x, &yq).unwrap();
        // The line is -5 + 5x; the means 1, 4, 9, 16 miss it by 1, -1, -1, 1, three
        // replicates each: SSLF = 12 on 2 df; SSPE = 4 × 0.02 = 0.08 on 8 df; F = 6 / 0.01.
        assert!((f - 600.0).abs() < 1e-6, "F {f}");
        assert!(p < 1e-6, "p {p}");
        let (f, p) = lack_of_fit(&x, &yl).unwrap();
        assert!(f.abs() < 1e-9 && p > 0.99, "a line: F {f}, p {p}");
        assert!(lack_of_fit(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]).is_none(), "no replicates, no test");
    }

    #[test]
    fn spearman_sees_a_monotone_curve_and_its_direction() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let y: Vec<f64> = x.iter().map(|v: &f64| v.exp()).collect();
        let (rho, up, down) = spearman(&x, &y).unwrap();
        assert!((rho - 1.0).abs() < 1e-12 && up < 1e-9 && down > 0.99);
        let yr: Vec<f64> = y.iter().rev().copied().collect();
        let (rho, up, down) = spearman(&x, &yr).unwrap();
        assert!((rho + 1.0).abs() < 1e-12 && down < 1e-9 && up > 0.99);
        // Ties get their mean rank: x ranks 1.5, 1.5, 3, 4.
        assert_eq!(ranks(&[2.0, 2.0, 5.0, 9.0]), vec![1.5, 1.5, 3.0, 4.0]);
        // rho = 0.4 for n = 5 (hand-computed ranks): t = 0.4 sqrt(3 / 0.84).
        let (rho, up, _) = spearman(&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 1.0, 4.0, 5.0, 3.0]).unwrap();
        assert!((rho - 0.6).abs() < 1e-12, "rho {rho}");
        assert!(up > 0.05 && up < 0.5, "p {up}");
    }

    #[test]
    fn one_sided_and_beyond_margin_p_values() {
        let d = Diff { d: 2.0, se: 1.0, df: 1e6 };
        // Normal limit: P(Z > 2) = 0.02275.
        assert!((d.p_greater() - 0.02275).abs() < 1e-4);
        assert!((d.p_less() - 0.97725).abs() < 1e-4);
        // Beyond ±0.5: P(Z > 1.5) = 0.0668, doubled.
        assert!((d.p_beyond(0.5) - 0.1336).abs() < 1e-3);
        // Inferior by more than 1: P(Z > 3) for -1 - 2 = -3.
        assert!((Diff { d: -4.0, se: 1.0, df: 1e6 }.p_inferior(1.0) - 0.00135).abs() < 1e-4);
    }

    #[test]
    fn known_values() {
        let e = estimate(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(e.mean, 2.5);
        // sd = 1.29099, se = 0.645497, t(3) = 3.182446
        assert!((e.ci - 3.182_446 * 0.645_497).abs() < 1e-5);
        assert_eq!(estimate(&[5.0]).ci, 0.0);
        let (a, b, r2) = linear_fit(&[1.0, 2.0, 3.0], &[3.0, 5.0, 7.0]);
        assert!((a - 1.0).abs() < 1e-12 && (b - 2.0).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn welch_matches_a_worked_example() {
        // Checked against scipy.stats.ttest_ind(a, b, equal_var=False):
        // t = -2.455356, df = 24.98853, p = 0.021378.
        let a = [27.5, 21.0, 19.0, 23.6, 17.0, 17.9, 16.9, 20.1, 21.9, 22.6, 23.1, 19.6, 19.0, 21.7, 21.4];
        let b = [27.1, 22.0, 20.8, 23.4, 23.4, 23.5, 25.8, 22.0, 24.8, 20.2, 21.9, 22.1, 22.9, 20.5, 24.4];
        let d = Diff::welch(&a, &b).unwrap();
        assert!((d.d / d.se + 2.455356).abs() < 1e-5, "t {}", d.d / d.se);
        assert!((d.df - 24.98853).abs() < 1e-4, "df {}", d.df);
        assert!((d.p_two_sided() - 0.021378).abs() < 1e-5, "p {}", d.p_two_sided());
    }

    #[test]
    fn exact_samples_and_equivalence() {
        let same = Diff::welch(&[5.0, 5.0, 5.0], &[5.0, 5.0, 5.0]).unwrap();
        assert_eq!(same.p_two_sided(), 1.0);
        assert_eq!(same.p_equivalent(0.5), 0.0, "no spread, no difference: equivalent");
        let apart = Diff::welch(&[6.0, 6.0, 6.0], &[5.0, 5.0, 5.0]).unwrap();
        assert_eq!(apart.p_two_sided(), 0.0);
        assert_eq!(apart.p_equivalent(0.5), 1.0);
        // Means 10.0 and 10.1 with small spread: equivalent within 1, not within 0.01.
        let a: Vec<f64> = (0..20).map(|i| 10.0 + 0.1 * ((i % 5) as f64 - 2.0)).collect();
        let b: Vec<f64> = a.iter().map(|x| x + 0.1).collect();
        let d = Diff::welch(&a, &b).unwrap();
        assert!(d.p_equivalent(1.0) < 1e-6);
        assert!(d.p_equivalent(0.01) > 0.5);
        assert!(d.p_not_below(1.0) < 1e-6, "a is not 1 below b");
        let p = Diff::paired(&b, &a).unwrap();
        assert_eq!(p.p_two_sided(), 0.0, "a constant paired difference is exact");
    }

    #[test]
    fn holm_adjusts_step_down_and_keeps_order() {
        let adj = holm(&[0.01, 0.04, 0.03, 0.005]);
        // sorted: 0.005*4=0.02, 0.01*3=0.03, 0.03*2=0.06, 0.04*1=0.04 -> max so far 0.06
        assert_eq!(adj, vec![0.03, 0.06, 0.06, 0.02]);
        assert_eq!(holm(&[]), Vec::<f64>::new());
        assert_eq!(holm(&[0.9, 0.9]), vec![1.0, 1.0]);
    }

    #[test]
    fn slope_of_noisy_line() {
        let x: Vec<f64> = (0..30).map(|i| (i % 6) as f64).collect();
        let y: Vec<f64> = x.iter().enumerate().map(|(i, v)| 2.0 * v + if i % 2 == 0 { 0.5 } else { -0.5 }).collect();
        let (b, p) = slope_test(&x, &y).unwrap();
        assert!((b - 2.0).abs() < 0.2 && p < 1e-10);
        let flat: Vec<f64> = (0..30).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let (_, p) = slope_test(&x, &flat).unwrap();
        assert!(p > 0.05);
    }

    #[test]
    fn the_rank_sum_on_counts_is_the_mann_whitney_of_the_expanded_samples() {
        // a: levels 0,1,1,2; b: levels 0,0,1 -> pairs a>b: (1>0)x2x2 + (2>0)x2 + (2>1) = 7, ties: (0,0)x2 + (1,1)x2 = 4.
        let d = Diff::rank_sum_counts(&[1.0, 2.0, 1.0], &[2.0, 1.0, 0.0]).unwrap();
        assert!((d.d - ((7.0 + 0.5 * 4.0) / 12.0 - 0.5)).abs() < 1e-12, "{d:?}");
        assert!(d.se > 0.0);
        let same = Diff::rank_sum_counts(&[5.0, 5.0], &[5.0, 5.0]).unwrap();
        assert_eq!(same.d, 0.0);
        // Everyone of a above everyone of b: significant, and the other way round.
        let up = Diff::rank_sum_counts(&[0.0, 0.0, 30.0], &[30.0, 0.0, 0.0]).unwrap();
        assert!(up.p_greater() < 1e-6 && up.p_less() > 0.99, "{up:?}");
        assert!(Diff::rank_sum_counts(&[1.0], &[1.0]).is_none(), "too few robots");
    }
}
