//! A guard for iceoryx2's service listing against a service whose creator died mid-creation.
//!
//! iceoryx2 0.10 creates a service's dynamic segment (`/dev/shm/iox2_*.dynamic`) empty and
//! write-only, then sizes and initialises it. A process killed in between (a `kill -9` right
//! after start) leaves a zero-size segment, and every later `Service::list` that reaches it
//! retries opening it every millisecond forever (a zero-size mapping is retried without its
//! timeout). [`listing`] runs the listing with a watcher that removes such segments once they
//! are [`STUCK_AFTER`] old: a creation takes microseconds, so one that old has no live creator,
//! and with the file gone the retry loop ends ("does not exist") and the listing goes on.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, SystemTime};

/// Age at which a zero-size dynamic segment is taken for an abandoned creation.
pub const STUCK_AFTER: Duration = Duration::from_secs(1);
const SHM: &str = "/dev/shm";

/// Remove every zero-size `iox2_*.dynamic` segment older than [`STUCK_AFTER`]; how many.
pub fn remove_abandoned() -> usize {
    let Ok(dir) = std::fs::read_dir(SHM) else {
        return 0;
    };
    let now = SystemTime::now();
    let mut n = 0;
    for e in dir.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if !(name.starts_with("iox2_") && name.ends_with(".dynamic")) {
            continue;
        }
        let Ok(m) = e.metadata() else { continue };
        let old = m
            .modified()
            .ok()
            .and_then(|t| now.duration_since(t).ok())
            .is_some_and(|age| age >= STUCK_AFTER);
        if m.len() == 0 && old && std::fs::remove_file(e.path()).is_ok() {
            tracing::warn!("removed {name}: an iceoryx2 service whose creator died while creating it");
            n += 1;
        }
    }
    n
}

/// Run `f` (an iceoryx2 listing) with a watcher that clears abandoned creations while it runs.
pub fn listing<R>(f: impl FnOnce() -> R) -> R {
    remove_abandoned();
    let done = AtomicBool::new(false);
    std::thread::scope(|s| {
        s.spawn(|| {
            let mut waited = Duration::ZERO;
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(20));
                waited += Duration::from_millis(20);
                // A listing takes milliseconds; one that takes longer may be stuck.
                if waited >= Duration::from_millis(500) {
                    remove_abandoned();
                    waited = Duration::ZERO;
                }
            }
        });
        let r = f();
        done.store(true, Ordering::Relaxed);
        r
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_abandoned_creation_is_removed_and_a_young_or_sized_one_is_kept() {
        let tag = format!("iox2_armctl_unstick_test_{}", std::process::id());
        let abandoned = format!("{SHM}/{tag}_a.dynamic");
        let young = format!("{SHM}/{tag}_b.dynamic");
        let sized = format!("{SHM}/{tag}_c.dynamic");
        std::fs::write(&abandoned, b"").unwrap();
        std::fs::write(&sized, b"x").unwrap();
        let old = SystemTime::now() - Duration::from_secs(5);
        for f in [&abandoned, &sized] {
            std::fs::File::options()
                .write(true)
                .open(f)
                .unwrap()
                .set_modified(old)
                .unwrap();
        }
        std::fs::write(&young, b"").unwrap();
        listing(|| ());
        assert!(
            !std::path::Path::new(&abandoned).exists(),
            "the abandoned creation is still there"
        );
        assert!(
            std::path::Path::new(&young).exists(),
            "a creation in progress was removed"
        );
        assert!(
            std::path::Path::new(&sized).exists(),
            "an initialised segment was removed"
        );
        for f in [&young, &sized] {
            let _ = std::fs::remove_file(f);
        }
    }
}
