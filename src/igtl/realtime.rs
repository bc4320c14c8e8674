//! Real-time scheduling for the sending thread of `emtsim stream`.
//!
//! A thread of the normal (CFS) class that sleeps until a deadline gets its core back only when
//! the scheduler next picks it: with other work on that core (a build, the clients, the
//! workbench) it wakes milliseconds late. Measured on the 2-core development VM with a compile
//! on both cores, a 22 ms `sleep` overshot by 7.9 ms at p99 in the normal class and by 0.10 ms
//! as `SCHED_FIFO` (README "emtsim stream"). So the loop asks for `SCHED_FIFO` at a low real-time
//! priority ([`STREAM_PRIORITY`]); Linux grants it to root or with `CAP_SYS_NICE` / an `rtprio`
//! limit, and otherwise the stream runs as before, with a note. The kernel's real-time throttling
//! (`sched_rt_runtime_us`, 95 % by default) keeps the rest of the machine alive even so.

/// The `SCHED_FIFO` priority asked for (1 is the lowest real-time priority, 99 the highest):
/// above every normal thread, below the kernel's own real-time threads.
pub const STREAM_PRIORITY: i32 = 10;

/// Puts the calling thread in the `SCHED_FIFO` class at `priority`. Threads it starts afterwards
/// inherit the class. Errors: `PermissionDenied` without the right to it, `Unsupported` off Linux.
pub fn raise_to_realtime(priority: i32) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: `pthread_self()` is the calling thread, always valid; `param` lives across the
        // call, which only reads it.
        let rc =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc == 0 {
            Ok(())
        } else {
            Err(std::io::Error::from_raw_os_error(rc))
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = priority;
        Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            "real-time scheduling is implemented for Linux only",
        ))
    }
}

/// Whether the calling thread is in the `SCHED_FIFO` class (false off Linux).
pub fn is_realtime() -> bool {
    #[cfg(target_os = "linux")]
    {
        let mut policy = 0;
        let mut param = libc::sched_param { sched_priority: 0 };
        // SAFETY: as above; both out-pointers point to live locals.
        let rc =
            unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
        rc == 0 && policy == libc::SCHED_FIFO
    }
    #[cfg(not(target_os = "linux"))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Raising succeeds exactly when the thread then is real-time, and a refusal is a permission
    /// error (the test runs as root in CI, where it succeeds; elsewhere it may be refused).
    #[test]
    fn raising_to_realtime_reports_what_the_kernel_did() {
        std::thread::spawn(|| {
            assert!(!is_realtime());
            match raise_to_realtime(STREAM_PRIORITY) {
                Ok(()) => assert!(is_realtime()),
                Err(e) => {
                    assert!(!is_realtime());
                    assert!(
                        matches!(
                            e.kind(),
                            std::io::ErrorKind::PermissionDenied | std::io::ErrorKind::Unsupported
                        ),
                        "{e}"
                    );
                }
            }
        })
        .join()
        .unwrap();
    }
}
