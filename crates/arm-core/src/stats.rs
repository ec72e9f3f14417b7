//! Allocation-free latency histogram for the hot path.
//!
//! Log-linear buckets (like HdrHistogram with 3 significant bits): values 0..16 ns exact, then
//! 16 sub-buckets per power of two, so any percentile is within 1/16 (6.25 %) of the true value.
//! Recording is O(1) and touches one counter; percentiles walk the fixed bucket array.

const SUB_BITS: u32 = 4;
const SUB: usize = 1 << SUB_BITS;
/// Powers of two covered: up to 2^48 ns (3.2 days), more than any loop gap.
const EXPONENTS: usize = 48 - SUB_BITS as usize + 1;
const BUCKETS: usize = SUB + EXPONENTS * SUB;

#[derive(Clone)]
pub struct Histogram {
    counts: [u64; BUCKETS],
    count: u64,
    sum: u128,
    min: u64,
    max: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for Histogram {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Histogram")
            .field("count", &self.count)
            .field("max", &self.max)
            .finish()
    }
}

/// Summary of a histogram in nanoseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Percentiles {
    pub count: u64,
    pub mean: f64,
    pub min: u64,
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub p999: u64,
    pub p9999: u64,
    pub max: u64,
}

impl Histogram {
    pub const fn new() -> Self {
        Self {
            counts: [0; BUCKETS],
            count: 0,
            sum: 0,
            min: u64::MAX,
            max: 0,
        }
    }

    fn index(v: u64) -> usize {
        if v < SUB as u64 {
            return v as usize;
        }
        let msb = 63 - v.leading_zeros(); // >= SUB_BITS
        let shift = msb - SUB_BITS;
        let sub = ((v >> shift) as usize) & (SUB - 1);
        let exp = (msb - SUB_BITS + 1) as usize;
        (exp * SUB + sub).min(BUCKETS - 1)
    }

    /// Upper edge of a bucket (the value reported for a percentile falling in it).
    fn upper(i: usize) -> u64 {
        if i < SUB {
            return i as u64;
        }
        let exp = i / SUB;
        let sub = (i % SUB) as u64;
        let shift = exp as u32 - 1;
        (((SUB as u64) | sub) << shift) + ((1u64 << shift) - 1)
    }

    #[inline]
    pub fn record(&mut self, v: u64) {
        self.counts[Self::index(v)] += 1;
        self.count += 1;
        self.sum += u128::from(v);
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }

    pub fn count(&self) -> u64 {
        self.count
    }
    pub fn max(&self) -> u64 {
        self.max
    }

    /// Value at quantile `p` in [0, 1]: the upper edge of the bucket holding it, clamped to max.
    pub fn quantile(&self, p: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((p * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Self::upper(i).min(self.max).max(self.min);
            }
        }
        self.max
    }

    pub fn percentiles(&self) -> Percentiles {
        if self.count == 0 {
            return Percentiles::default();
        }
        Percentiles {
            count: self.count,
            mean: self.sum as f64 / self.count as f64,
            min: self.min,
            p50: self.quantile(0.5),
            p90: self.quantile(0.9),
            p99: self.quantile(0.99),
            p999: self.quantile(0.999),
            p9999: self.quantile(0.9999),
            max: self.max,
        }
    }

    pub fn merge(&mut self, other: &Histogram) {
        for (a, b) in self.counts.iter_mut().zip(other.counts.iter()) {
            *a += b;
        }
        self.count += other.count;
        self.sum += other.sum;
        self.min = self.min.min(other.min);
        self.max = self.max.max(other.max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn bucket_edges_are_monotone_and_contain_their_values() {
        let mut prev = 0;
        for i in 1..BUCKETS {
            assert!(Histogram::upper(i) > prev, "bucket {i}");
            prev = Histogram::upper(i);
        }
        let mut rng = SplitMix64::new(9);
        for _ in 0..100_000 {
            let v = (rng.next_u64() >> 16) >> (rng.next_u64() % 40);
            let i = Histogram::index(v);
            assert!(
                Histogram::upper(i) >= v && (i == 0 || Histogram::upper(i - 1) < v),
                "v={v}"
            );
        }
    }

    #[test]
    fn percentiles_within_resolution_of_exact() {
        let mut rng = SplitMix64::new(5);
        let mut h = Histogram::new();
        let mut vals: Vec<u64> = (0..50_000).map(|_| (rng.unit().powi(3) * 2e6) as u64 + 100).collect();
        for &v in &vals {
            h.record(v);
        }
        vals.sort_unstable();
        for p in [0.5, 0.9, 0.99, 0.999] {
            let exact = vals[((p * vals.len() as f64).ceil() as usize).max(1) - 1] as f64;
            let got = h.quantile(p) as f64;
            assert!(
                got >= exact && got <= exact * (1.0 + 1.0 / 16.0) + 1.0,
                "p{p}: got {got}, exact {exact}"
            );
        }
        assert_eq!(h.percentiles().max, *vals.last().unwrap());
        assert_eq!(h.percentiles().min, vals[0]);
    }

    #[test]
    fn empty_histogram_reports_zeros() {
        assert_eq!(Histogram::new().percentiles(), Percentiles::default());
    }
}
