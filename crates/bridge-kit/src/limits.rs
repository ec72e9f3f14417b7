//! The plant's torque limits: what it announces as `PlantInfo::tau_max` is what it enforces.

use msgs::MAX_DOF;

/// Clip `tau` to |tau_i| <= tau_max_i on the first `dof` joints (an infinite limit lets the
/// torque through). Returns the torque to apply and whether any joint was clipped
/// (`TORQUE_SATURATED`). Entries past `dof` are zero. Allocation-free.
#[inline]
pub fn saturate(tau: &[f64; MAX_DOF], tau_max: &[f64; MAX_DOF], dof: usize) -> ([f64; MAX_DOF], bool) {
    let mut out = [0.0; MAX_DOF];
    let mut clipped = false;
    for j in 0..dof.min(MAX_DOF) {
        let lim = tau_max[j];
        out[j] = tau[j].clamp(-lim, lim);
        clipped |= out[j] != tau[j];
    }
    (out, clipped)
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::pack;

    #[test]
    fn clips_each_joint_at_its_limit_and_says_so() {
        let lim: [f64; MAX_DOF] = pack(&[10.0, f64::INFINITY, 2.0]);
        let (t, c) = saturate(&pack(&[12.0, -1e200, -1.5]), &lim, 3);
        assert_eq!(t[..3], [10.0, -1e200, -1.5]);
        assert!(c);
        let (t, c) = saturate(&pack(&[-3.0, 4.0, -2.0]), &lim, 3);
        assert_eq!(t[..3], [-3.0, 4.0, -2.0]);
        assert!(!c, "exactly at the limit is not clipped");
        let (t, c) = saturate(&pack(&[-30.0, 0.0, 2.5]), &lim, 3);
        assert_eq!(t[..3], [-10.0, 0.0, 2.0]);
        assert!(c);
        // Never beyond the limit, whatever comes in.
        for x in [-1e300, -5.0, 0.0, 7.5, 1e300] {
            let (t, _) = saturate(&pack(&[x, x, x]), &lim, 3);
            assert!((0..3).all(|j| t[j].abs() <= lim[j]), "{x}: {t:?}");
        }
    }
}
