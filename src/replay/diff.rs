//! The replayed torques against the recorded ones: bit for bit, and per joint the largest
//! difference and where it is.

use super::plant::Step;
use msgs::TorqueCommand;
use serde::Serialize;
use std::collections::HashMap;

/// The largest |tau_replay - tau_recorded| of one joint and where it is.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct JointDiff {
    pub joint: String,
    pub max_abs_diff_nm: f64,
    /// Simulated time of the replayed state where it is, s (0 when no difference).
    pub at_t_s: f64,
    /// The recorded state's seq there.
    pub at_state_seq: u64,
}

/// Where the replay first differs.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FirstDifference {
    pub t_s: f64,
    pub state_seq: u64,
    pub tau_recorded: Vec<f64>,
    pub tau_replayed: Vec<f64>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Comparison {
    /// States with a recorded answer (the rest: the recording holds no command for them).
    pub compared: u64,
    pub unmatched: u64,
    /// Compared states whose torques are the same bit for bit (every joint).
    pub identical: u64,
    /// Compared states whose command flags (SAFE, FINAL) differ.
    pub flag_mismatches: u64,
    pub per_joint: Vec<JointDiff>,
    pub first_difference: Option<FirstDifference>,
}

impl Comparison {
    pub fn bit_identical(&self) -> bool {
        self.compared > 0 && self.identical == self.compared && self.flag_mismatches == 0
    }
    pub fn max_abs_diff_nm(&self) -> f64 {
        self.per_joint.iter().map(|j| j.max_abs_diff_nm).fold(0.0, f64::max)
    }
}

/// |a - b|, and +inf when exactly one of them is NaN (a NaN on both sides is no difference).
fn gap(a: f64, b: f64) -> f64 {
    match (a.is_nan(), b.is_nan()) {
        (false, false) => (a - b).abs(),
        (true, true) => 0.0,
        _ => f64::INFINITY,
    }
}

/// The recorded command answering each recorded state seq (the first one: in real time a stale
/// tick answers the same state again).
pub fn recorded_answers(commands: impl Iterator<Item = TorqueCommand>) -> HashMap<u64, TorqueCommand> {
    let mut map = HashMap::new();
    for c in commands {
        map.entry(c.state_seq).or_insert(c);
    }
    map
}

/// Compare `replayed[k]` (the answer to `steps[k]`) with the recorded answer to that state.
/// `row` gets every compared state: (step, recorded, replayed), for diff.csv.
pub fn compare(
    steps: &[Step],
    recorded: &HashMap<u64, TorqueCommand>,
    replayed: &[TorqueCommand],
    joints: &[String],
    period_s: f64,
    mut row: impl FnMut(&Step, &TorqueCommand, &TorqueCommand),
) -> Comparison {
    let n = joints.len();
    let mut c = Comparison {
        compared: 0,
        unmatched: 0,
        identical: 0,
        flag_mismatches: 0,
        per_joint: joints
            .iter()
            .map(|j| JointDiff {
                joint: j.clone(),
                max_abs_diff_nm: 0.0,
                at_t_s: 0.0,
                at_state_seq: 0,
            })
            .collect(),
        first_difference: None,
    };
    for (k, (step, got)) in steps.iter().zip(replayed).enumerate() {
        let Some(want) = recorded.get(&step.recorded_seq) else {
            c.unmatched += 1;
            continue;
        };
        c.compared += 1;
        row(step, want, got);
        let t = k as f64 * period_s;
        let same = (0..n).all(|j| want.tau[j].to_bits() == got.tau[j].to_bits());
        if same {
            c.identical += 1;
        } else if c.first_difference.is_none() {
            c.first_difference = Some(FirstDifference {
                t_s: t,
                state_seq: step.recorded_seq,
                tau_recorded: want.tau[..n].to_vec(),
                tau_replayed: got.tau[..n].to_vec(),
            });
        }
        if want.flags != got.flags {
            c.flag_mismatches += 1;
        }
        for (j, d) in c.per_joint.iter_mut().enumerate() {
            let g = gap(want.tau[j], got.tau[j]);
            if g > d.max_abs_diff_nm {
                d.max_abs_diff_nm = g;
                d.at_t_s = t;
                d.at_state_seq = step.recorded_seq;
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(state_seq: u64, tau: [f64; 2]) -> TorqueCommand {
        let mut c = TorqueCommand {
            state_seq,
            dof: 2,
            ..Default::default()
        };
        c.tau[..2].copy_from_slice(&tau);
        c
    }
    fn step(k: u64, recorded_seq: u64) -> Step {
        Step {
            state: msgs::JointState {
                seq: k,
                ..Default::default()
            },
            recorded_seq,
            recorded_stamp_ns: 0,
        }
    }

    #[test]
    fn the_largest_difference_per_joint_is_found_with_its_place() {
        let steps: Vec<Step> = (0..4).map(|k| step(k, 10 + k)).collect();
        // The recording answered states 10, 11 and 13 (12's answer was lost).
        let rec = recorded_answers(
            [
                cmd(10, [1.0, 2.0]),
                cmd(11, [1.0, 2.0]),
                cmd(11, [9.0, 9.0]),
                cmd(13, [0.5, f64::NAN]),
            ]
            .into_iter(),
        );
        let replay = [
            cmd(0, [1.0, 2.0]),
            cmd(1, [1.25, 2.0]),
            cmd(2, [7.0, 7.0]),
            cmd(3, [0.0, 1.0]),
        ];
        let joints = ["a".to_string(), "b".to_string()];
        let mut rows = 0;
        let c = compare(&steps, &rec, &replay, &joints, 1e-3, |_, _, _| rows += 1);
        assert_eq!((c.compared, c.unmatched, c.identical, rows), (3, 1, 1, 3));
        assert_eq!(c.per_joint[0].max_abs_diff_nm, 0.5);
        assert_eq!(c.per_joint[0].at_state_seq, 13);
        assert!((c.per_joint[0].at_t_s - 3e-3).abs() < 1e-15);
        // A NaN against a number is an infinite difference, never none.
        assert_eq!(c.per_joint[1].max_abs_diff_nm, f64::INFINITY);
        let first = c.first_difference.clone().unwrap();
        assert_eq!((first.state_seq, first.tau_replayed[0]), (11, 1.25));
        assert!(!c.bit_identical());
        // -0.0 and 0.0 differ in their bits: "bit-identical" means it.
        let c = compare(
            &steps[..1],
            &recorded_answers([cmd(10, [0.0, 0.0])].into_iter()),
            &[cmd(0, [-0.0, 0.0])],
            &joints,
            1e-3,
            |_, _, _| {},
        );
        assert_eq!((c.identical, c.max_abs_diff_nm()), (0, 0.0));
    }
}
