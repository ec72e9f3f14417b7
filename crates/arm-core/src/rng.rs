//! A tiny seedable PRNG (SplitMix64) so that noise and test inputs are reproducible bit for bit
//! on every platform without a dependency.

#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

impl SplitMix64 {
    /// Standard normal sample (Box-Muller; one of the pair is discarded for simplicity).
    pub fn gaussian(&mut self) -> f64 {
        let u1 = self.unit().max(f64::MIN_POSITIVE);
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moments(xs: &[f64]) -> (f64, f64, f64, f64) {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let m = |k: i32| xs.iter().map(|x| (x - mean).powi(k)).sum::<f64>() / n;
        let var = m(2);
        (mean, var, m(3) / var.powf(1.5), m(4) / (var * var) - 3.0)
    }

    #[test]
    fn gaussian_has_the_moments_and_mass_of_a_standard_normal() {
        let mut r = SplitMix64::new(42);
        let xs: Vec<f64> = (0..200_000).map(|_| r.gaussian()).collect();
        let (mean, var, skew, kurt) = moments(&xs);
        // Standard errors at n = 2e5: mean 0.0022, skewness 0.0055, excess kurtosis 0.011.
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01, "mean {mean} var {var}");
        assert!(
            skew.abs() < 0.03 && kurt.abs() < 0.06,
            "skewness {skew} excess kurtosis {kurt}"
        );
        // 68.27 % within one standard deviation, 95.45 % within two.
        let within = |k: f64| xs.iter().filter(|x| x.abs() < k).count() as f64 / xs.len() as f64;
        assert!((within(1.0) - 0.6827).abs() < 0.005, "{}", within(1.0));
        assert!((within(2.0) - 0.9545).abs() < 0.003, "{}", within(2.0));
    }

    #[test]
    fn unit_is_uniform_on_0_1() {
        let mut r = SplitMix64::new(7);
        let xs: Vec<f64> = (0..200_000).map(|_| r.unit()).collect();
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
        let (mean, var, skew, _) = moments(&xs);
        assert!((mean - 0.5).abs() < 0.003 && (var - 1.0 / 12.0).abs() < 0.001 && skew.abs() < 0.02);
        // Ten equal bins, each within 3 % of a tenth.
        let mut bins = [0usize; 10];
        xs.iter().for_each(|x| bins[(x * 10.0) as usize] += 1);
        assert!(
            bins.iter().all(|b| (*b as f64 / 20_000.0 - 1.0).abs() < 0.03),
            "{bins:?}"
        );
    }

    #[test]
    fn the_stream_is_the_reference_splitmix64() {
        // Published test vectors of Vigna's splitmix64.c (seed 0; seed 1234567): the same bits on
        // every platform is what "reproducible" means here.
        assert_eq!(SplitMix64::new(0).next_u64(), 0xE220_A839_7B1D_CDAF);
        let mut r = SplitMix64::new(1_234_567);
        let got: Vec<u64> = (0..3).map(|_| r.next_u64()).collect();
        assert_eq!(
            got,
            [
                6_457_827_717_110_365_317,
                3_203_168_211_198_807_973,
                9_817_491_932_198_370_423
            ]
        );
    }

    #[test]
    fn different_seeds_give_different_uncorrelated_streams() {
        // Neighbouring seeds (as scenarios use: seed, seed + 1 per joint) must not shadow each
        // other.
        let (mut a, mut b) = (SplitMix64::new(1), SplitMix64::new(2));
        let n = 100_000;
        let pairs: Vec<(f64, f64)> = (0..n).map(|_| (a.gaussian(), b.gaussian())).collect();
        let corr = pairs.iter().map(|(x, y)| x * y).sum::<f64>() / n as f64;
        // Standard error of the correlation of independent unit normals: 1/sqrt(n) = 0.003.
        assert!(corr.abs() < 0.015, "seeds 1 and 2 correlate: {corr}");
        // Nor does one stream correlate with itself shifted by one sample.
        let mut c = SplitMix64::new(3);
        let xs: Vec<f64> = (0..n).map(|_| c.gaussian()).collect();
        let lag1 = xs.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (n - 1) as f64;
        assert!(lag1.abs() < 0.015, "lag-1 autocorrelation {lag1}");
    }
}
