//! Waiting for absolute deadlines: sleep (or wait for a socket) until `spin` before the
//! deadline, then spin on the monotonic clock to it. Deadlines are absolute (`start + k period`),
//! so a late wake-up never shifts the ones after it.

use std::time::{Duration, Instant};

/// Sleeps until `spin` before `deadline`, then spins to it.
pub fn sleep_until(deadline: Instant, spin: Duration) {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        let left = deadline - now;
        if left > spin {
            std::thread::sleep(left - spin);
        } else {
            std::hint::spin_loop();
        }
    }
}

/// What ended a [`wait`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Woke {
    /// The deadline passed.
    Deadline,
    /// A socket became readable before the spin phase.
    Readable,
}

/// Waits until `deadline` as [`sleep_until`] does, except that the sleep ends early when one of
/// `fds` becomes readable (then the caller drains it, time-stamping its packets as they arrive,
/// and waits again).
#[cfg(unix)]
pub fn wait(deadline: Instant, spin: Duration, fds: &[std::os::fd::RawFd]) -> Woke {
    let mut polls = [libc::pollfd {
        fd: -1,
        events: libc::POLLIN,
        revents: 0,
    }; 4];
    let n = fds.len().min(polls.len());
    for (p, fd) in polls.iter_mut().zip(fds) {
        p.fd = *fd;
    }
    loop {
        let now = Instant::now();
        if now >= deadline {
            return Woke::Deadline;
        }
        let left = deadline - now;
        if left <= spin {
            std::hint::spin_loop();
            continue;
        }
        let sleep = left - spin;
        // SAFETY: `polls[..n]` are initialised pollfd records that live across the call; the
        // timeout is a valid timespec.
        let ready = unsafe {
            #[cfg(target_os = "linux")]
            {
                let ts = libc::timespec {
                    tv_sec: sleep.as_secs() as libc::time_t,
                    tv_nsec: sleep.subsec_nanos() as libc::c_long,
                };
                libc::ppoll(polls.as_mut_ptr(), n as libc::nfds_t, &ts, std::ptr::null())
            }
            #[cfg(not(target_os = "linux"))]
            {
                libc::poll(
                    polls.as_mut_ptr(),
                    n as libc::nfds_t,
                    sleep.as_millis().min(i32::MAX as u128) as libc::c_int,
                )
            }
        };
        if ready > 0 {
            return Woke::Readable;
        }
        // 0: the sleep ended; -1: a signal (EINTR) woke it: either way, look at the clock again
    }
}

/// Waits until `deadline` (no sockets to watch on this platform).
#[cfg(not(unix))]
pub fn wait(deadline: Instant, spin: Duration, _fds: &[i32]) -> Woke {
    sleep_until(deadline, spin);
    Woke::Deadline
}

/// Percentile `p` (0 to 100) of sorted values, nearest rank; NaN for none.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// The process's CPU time so far (user + system), s; `None` where it cannot be read.
pub fn cpu_time_s() -> Option<f64> {
    #[cfg(unix)]
    {
        // SAFETY: getrusage writes into the zeroed struct it is given.
        let mut r: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut r) } != 0 {
            return None;
        }
        let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        Some(tv(r.ru_utime) + tv(r.ru_stime))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), 50.0);
        assert_eq!(percentile(&v, 99.0), 99.0);
        assert_eq!(percentile(&v, 100.0), 100.0);
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert!(percentile(&[], 50.0).is_nan());
    }

    #[test]
    fn sleeping_until_a_deadline_never_returns_early() {
        for k in 1..=5 {
            let d = Instant::now() + Duration::from_micros(300 * k);
            sleep_until(d, Duration::from_micros(100));
            assert!(Instant::now() >= d);
        }
    }
}
