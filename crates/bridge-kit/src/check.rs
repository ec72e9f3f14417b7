//! Which torque commands a plant applies.

use msgs::{TorqueCommand, MAX_DOF};

/// Why a command is not applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// `dof` is not the plant's, or torques beyond `dof` are not zero.
    Dof = 0,
    /// A torque of the first `dof` is NaN or infinite.
    NonFinite = 1,
    /// It answers a state this plant has not published yet.
    Future = 2,
    /// It answers a state older than `plant.max_command_age_ms`.
    TooOld = 3,
}

impl Reject {
    pub const ALL: [Reject; 4] = [Reject::Dof, Reject::NonFinite, Reject::Future, Reject::TooOld];

    pub fn text(self) -> &'static str {
        match self {
            Reject::Dof => "wrong DOF",
            Reject::NonFinite => "non-finite torque",
            Reject::Future => "answers a state not yet published",
            Reject::TooOld => "answers a state older than plant.max_command_age_ms",
        }
    }
}

/// The command checks of one plant, with the rejection counts.
#[derive(Debug, Clone)]
pub struct CommandCheck {
    dof: usize,
    max_age_ns: u64,
    /// Seq and stamp of the last state published (none yet: every command answers the future).
    last_state: Option<(u64, u64)>,
    counts: [u64; 4],
    /// First rejected command of each kind (seq, state_seq), until it is logged.
    first: [Option<(u64, u64)>; 4],
    /// Kinds already logged: later ones are counted only.
    logged: u32,
}

impl CommandCheck {
    pub fn new(dof: usize, max_command_age_ns: u64) -> Self {
        Self {
            dof: dof.min(MAX_DOF),
            max_age_ns: max_command_age_ns,
            last_state: None,
            counts: [0; 4],
            first: [None; 4],
            logged: 0,
        }
    }

    /// From the plant's `plant.max_command_age_ms`.
    pub fn from_plant(s: &scenario::PlantDescription) -> Self {
        Self::new(s.dof(), (s.plant.max_command_age_s * 1e9) as u64)
    }

    /// Record the state just published: commands may answer it from now on.
    #[inline]
    pub fn published(&mut self, seq: u64, stamp_ns: u64) {
        self.last_state = Some((seq, stamp_ns));
    }

    /// Seq and stamp of the last state published.
    pub fn last_state(&self) -> Option<(u64, u64)> {
        self.last_state
    }

    /// A command is applied only with our DOF, finite torques, and answering a state that was
    /// published and is not too old.
    #[inline]
    pub fn check(&self, c: &TorqueCommand) -> Result<(), Reject> {
        let n = self.dof;
        if c.dof as usize != n || c.tau[n..MAX_DOF].iter().any(|t| *t != 0.0) {
            return Err(Reject::Dof);
        }
        if !c.tau[..n].iter().all(|t| t.is_finite()) {
            return Err(Reject::NonFinite);
        }
        let Some((seq, stamp)) = self.last_state else {
            return Err(Reject::Future);
        };
        if c.state_seq > seq || c.state_stamp_ns > stamp {
            return Err(Reject::Future);
        }
        if stamp.saturating_sub(c.state_stamp_ns) > self.max_age_ns {
            return Err(Reject::TooOld);
        }
        Ok(())
    }

    /// [`check`](Self::check), counting a rejection and keeping the first of each kind for
    /// [`log_new_rejections`](Self::log_new_rejections).
    #[inline]
    pub fn validate(&mut self, c: &TorqueCommand) -> Result<(), Reject> {
        let r = self.check(c);
        if let Err(r) = r {
            let i = r as usize;
            self.counts[i] += 1;
            if self.logged & (1 << i) == 0 && self.first[i].is_none() {
                self.first[i] = Some((c.seq, c.state_seq));
            }
        }
        r
    }

    /// All rejections so far.
    pub fn rejected(&self) -> u64 {
        self.counts.iter().sum()
    }

    pub fn rejected_for(&self, r: Reject) -> u64 {
        self.counts[r as usize]
    }

    /// Log the first rejection of each kind not logged yet. Call it at a low rate (with the
    /// timing report) and at the end, not per tick: formatting and writing a log line is not
    /// for the 1 kHz path.
    pub fn log_new_rejections(&mut self) {
        for r in Reject::ALL {
            let i = r as usize;
            if let Some((seq, state_seq)) = self.first[i].take() {
                self.logged |= 1 << i;
                tracing::error!(
                    "rejected command seq {seq} (state {state_seq}): {}; further rejections of this kind are counted only",
                    r.text()
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::pack;

    fn ok_cmd() -> TorqueCommand {
        TorqueCommand {
            seq: 7,
            stamp_ns: 1_000,
            state_seq: 10,
            state_stamp_ns: 900,
            dof: 2,
            flags: 0,
            tau: pack(&[1.0, -2.0]),
        }
    }

    fn check() -> CommandCheck {
        let mut c = CommandCheck::new(2, 100);
        c.published(10, 950);
        c
    }

    #[test]
    fn a_good_command_passes() {
        assert_eq!(check().check(&ok_cmd()), Ok(()));
        // Answering the newest state exactly, and at exactly the maximum age, is fine.
        let mut c = check();
        c.published(10, 1_000);
        assert_eq!(c.check(&ok_cmd()), Ok(()));
    }

    #[test]
    fn before_the_first_state_every_command_answers_the_future() {
        let c = CommandCheck::new(2, 100);
        let zero = TorqueCommand {
            state_seq: 0,
            state_stamp_ns: 0,
            ..ok_cmd()
        };
        assert_eq!(c.check(&zero), Err(Reject::Future));
    }

    #[test]
    fn each_reason_is_detected() {
        let c = check();
        let cases = [
            (TorqueCommand { dof: 3, ..ok_cmd() }, Reject::Dof),
            (
                TorqueCommand {
                    tau: pack(&[1.0, 0.0, 5.0]),
                    ..ok_cmd()
                },
                Reject::Dof,
            ),
            (
                TorqueCommand {
                    tau: pack(&[f64::NAN, 0.0]),
                    ..ok_cmd()
                },
                Reject::NonFinite,
            ),
            (
                TorqueCommand {
                    tau: pack(&[0.0, f64::NEG_INFINITY]),
                    ..ok_cmd()
                },
                Reject::NonFinite,
            ),
            (
                TorqueCommand {
                    state_seq: 11,
                    ..ok_cmd()
                },
                Reject::Future,
            ),
            (
                TorqueCommand {
                    state_stamp_ns: 951,
                    ..ok_cmd()
                },
                Reject::Future,
            ),
            (
                TorqueCommand {
                    state_stamp_ns: 849,
                    ..ok_cmd()
                },
                Reject::TooOld,
            ),
        ];
        for (cmd, want) in cases {
            assert_eq!(c.check(&cmd), Err(want), "{cmd:?}");
        }
    }

    #[test]
    fn rejections_are_counted_per_kind() {
        let mut c = check();
        for _ in 0..3 {
            assert!(c.validate(&TorqueCommand { dof: 1, ..ok_cmd() }).is_err());
        }
        assert!(c
            .validate(&TorqueCommand {
                state_seq: 99,
                ..ok_cmd()
            })
            .is_err());
        assert!(c.validate(&ok_cmd()).is_ok());
        assert_eq!(c.rejected(), 4);
        assert_eq!(c.rejected_for(Reject::Dof), 3);
        assert_eq!(c.rejected_for(Reject::Future), 1);
        assert_eq!(c.rejected_for(Reject::TooOld), 0);
        // The first of each kind waits for the log; once logged, later ones are not kept.
        assert_eq!(c.first[Reject::Dof as usize], Some((7, 10)));
        c.log_new_rejections();
        assert!(c.first.iter().all(Option::is_none));
        c.validate(&TorqueCommand { dof: 1, ..ok_cmd() }).unwrap_err();
        assert!(c.first.iter().all(Option::is_none));
        assert_eq!(c.rejected(), 5);
    }
}
