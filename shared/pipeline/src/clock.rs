//! The graph's shared clock: `CLOCK_MONOTONIC` in nanoseconds, the same in every process of the
//! machine (unlike `Instant`, whose values cannot be sent), so stage timestamps of different
//! processes subtract.

/// Nanoseconds on the shared monotonic clock.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    debug_assert_eq!(rc, 0);
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Stamps an output header: the input's episode, seed and capture time, this stage's sequence
/// number and its start and end on the shared clock (the end is now).
pub fn stamp(topic: msgs::Topic, input: &msgs::Header, sequence: u64, start_ns: u64) -> msgs::Header {
    let mut h = msgs::Header::new(topic, input.episode, sequence, input.seed, input.capture_ns);
    h.stage_start_ns = start_ns;
    h.stage_end_ns = now_ns();
    h
}

/// Milliseconds between two clock readings (0 when `end` precedes `start`).
pub fn ms_between(start_ns: u64, end_ns: u64) -> f64 {
    end_ns.saturating_sub(start_ns) as f64 / 1e6
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_moves_forward() {
        let a = now_ns();
        let b = now_ns();
        assert!(b >= a && a > 0);
        assert_eq!(ms_between(2_000_000, 5_000_000), 3.0);
        assert_eq!(ms_between(5, 2), 0.0);
    }
}
