//! The file source: a finished recording played into the model on the recording's own clock
//! (the messages' stamps: CLOCK_MONOTONIC in real time, simulated time in lockstep), with play,
//! pause, seek and speed.

use super::model::Model;
use recording::Msg;

pub struct Player {
    msgs: Vec<Msg>,
    /// Per message: the newest stamp seen up to it, from the first one, ns. Monotone, so a
    /// position is a binary search (PlantInfo has no stamp: it takes its predecessor's).
    at_ns: Vec<u64>,
    /// Messages fed to the model so far.
    next: usize,
    pos_ns: f64,
    pub speed: f64,
    pub playing: bool,
}

impl Player {
    pub fn new(msgs: Vec<Msg>, speed: f64) -> Self {
        let base = msgs.iter().map(|m| m.wire.stamp_ns()).find(|s| *s > 0).unwrap_or(0);
        let mut newest = base;
        let at_ns = msgs
            .iter()
            .map(|m| {
                newest = newest.max(m.wire.stamp_ns());
                newest - base
            })
            .collect();
        Player {
            msgs,
            at_ns,
            next: 0,
            pos_ns: 0.0,
            speed,
            playing: true,
        }
    }

    /// Length of the recording on its clock, s.
    pub fn duration_s(&self) -> f64 {
        self.at_ns.last().map_or(0.0, |n| *n as f64 / 1e9)
    }
    pub fn position_s(&self) -> f64 {
        self.pos_ns / 1e9
    }
    pub fn at_end(&self) -> bool {
        self.next >= self.msgs.len()
    }

    /// Play `wall_s` of wall time at the current speed (nothing while paused).
    pub fn advance(&mut self, wall_s: f64, m: &mut Model) {
        if self.playing {
            let to = self.position_s() + wall_s * self.speed;
            self.go_to(to, m);
        }
    }

    /// Move by `delta_s` on the recording's clock (back: the model is rebuilt from the start).
    pub fn seek(&mut self, delta_s: f64, m: &mut Model) {
        self.go_to(self.position_s() + delta_s, m);
    }

    pub fn go_to(&mut self, to_s: f64, m: &mut Model) {
        let to_s = to_s.clamp(0.0, self.duration_s());
        let to_ns = to_s * 1e9;
        if to_ns < self.pos_ns {
            m.reset();
            self.next = 0;
        }
        let end = self.at_ns.partition_point(|a| (*a as f64) <= to_ns);
        for msg in &self.msgs[self.next.min(end)..end] {
            m.feed(&msg.wire);
        }
        self.next = self.next.max(end);
        self.pos_ns = to_ns;
    }

    pub fn faster(&mut self) {
        self.speed = (self.speed * 2.0).min(1024.0);
    }
    pub fn slower(&mut self) {
        self.speed = (self.speed / 2.0).max(1.0 / 64.0);
    }

    pub fn describe(&self, file: &str) -> String {
        let state = if self.at_end() {
            "end of recording"
        } else if self.playing {
            "playing"
        } else {
            "paused"
        };
        format!(
            "file {file}: {:.2} / {:.2} s x{} {state}",
            self.position_s(),
            self.duration_s(),
            self.speed
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::ControllerStatus;
    use recording::Wire;

    fn status(k: u64) -> Msg {
        Msg {
            log_time_ns: k,
            wire: Wire::ControllerStatus(ControllerStatus {
                seq: k,
                stamp_ns: 1_000 + k * 20_000_000,
                t: k as f64 * 0.02,
                dof: 1,
                ..Default::default()
            }),
        }
    }

    #[test]
    fn play_seek_back_and_forth_feed_exactly_the_messages_up_to_the_position() {
        let mut p = Player::new((0..100).map(status).collect(), 2.0);
        let mut m = Model::default();
        assert!((p.duration_s() - 1.98).abs() < 1e-12);
        // 0.25 s of wall time at x2: 0.5 s of recording, statuses 0..=25.
        p.advance(0.25, &mut m);
        assert_eq!(m.status.map(|s| s.seq), Some(25));
        assert_eq!(m.received[2], 26);
        p.seek(-0.3, &mut m);
        assert_eq!((m.status.map(|s| s.seq), m.received[2]), (Some(10), 11));
        p.playing = false;
        p.advance(10.0, &mut m);
        assert_eq!(m.received[2], 11);
        p.seek(100.0, &mut m);
        assert!(p.at_end());
        assert_eq!((m.status.map(|s| s.seq), m.received[2]), (Some(99), 100));
    }
}
