//! Real-time setup of a control thread (Linux): timer slack, CPU affinity, `SCHED_FIFO`,
//! locked memory.
//!
//! - Timer slack 1 ns (`PR_SET_TIMERSLACK`): the kernel otherwise may wake a sleeping
//!   normal-priority thread up to 50 us late, a twentieth of a tick.
//! - The CPU, when one is given (`loop.cpus`, [`crate::config::CpuPlacement`]:
//!   `sched_setaffinity` of the calling thread only). Refused (a CPU the process may not run
//!   on), it is a warning and the thread runs where it was allowed to.
//! - `SCHED_FIFO` at `priority` (1..=99) when asked (`loop.rt_priority`), and
//!   `mlockall(MCL_CURRENT)` so that the pages allocated at setup (buffers, histograms) do not
//!   fault inside the loop. Both need `CAP_SYS_NICE` / `CAP_IPC_LOCK` (root);
//!   refused, they are reported and the run goes on with normal scheduling.
//!
//! Call it on the control thread after every helper thread has been started: threads inherit
//! the policy of the thread that creates them. When the loop is over, [`release_thread`]
//! gives the thread its CPUs back, so that what is left of a process (its reports, the
//! teardown of its ports) runs on any CPU: in a launch both control threads share one CPU,
//! and two processes ending at once would otherwise end one after the other on it.

/// What [`configure_thread`] achieved.
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct RtStatus {
    /// `SCHED_FIFO` priority in effect (0: normal scheduling).
    pub fifo_priority: u32,
    /// The CPU the thread is pinned to, if it is.
    #[serde(default)]
    pub cpu: Option<usize>,
    /// Memory locked with `mlockall`.
    pub memory_locked: bool,
    /// Why something was refused, if it was.
    pub warnings: Vec<String>,
}

/// The calling thread's affinity mask, `None` if it cannot be read.
#[cfg(target_os = "linux")]
fn thread_mask() -> Option<libc::cpu_set_t> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; sched_getaffinity writes at most
    // size_of::<cpu_set_t>() bytes into it; pid 0 is the calling thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        (libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) == 0)
            .then_some(set)
    }
}

/// The CPUs of `set`, in order.
#[cfg(target_os = "linux")]
fn cpus_of(set: &libc::cpu_set_t) -> impl DoubleEndedIterator<Item = usize> + '_ {
    // SAFETY: CPU_ISSET reads the set for an index below CPU_SETSIZE.
    (0..libc::CPU_SETSIZE as usize).filter(move |&c| unsafe { libc::CPU_ISSET(c, set) })
}

/// The last CPU the calling thread may run on (its affinity mask), `None` if the mask
/// cannot be read (or off Linux).
pub fn last_allowed_cpu() -> Option<usize> {
    #[cfg(target_os = "linux")]
    {
        cpus_of(&thread_mask()?).next_back()
    }
    #[cfg(not(target_os = "linux"))]
    None
}

/// Takes `cpus` out of the calling thread's affinity mask, if it keeps at least one CPU
/// (threads it starts afterwards inherit the mask): a helper thread kept off the control
/// threads' CPUs. Returns whether the mask changed (`false` off Linux, when the mask cannot
/// be read or set, or when nothing would be left).
pub fn avoid_cpus(cpus: &[usize]) -> bool {
    #[cfg(target_os = "linux")]
    {
        let Some(mut set) = thread_mask() else {
            return false;
        };
        let mut changed = false;
        // SAFETY: CPU_ISSET / CPU_CLR / CPU_COUNT take indices below CPU_SETSIZE;
        // sched_setaffinity reads size_of::<cpu_set_t>() bytes of the set; pid 0 is the
        // calling thread.
        unsafe {
            for &c in cpus.iter().filter(|&&c| c < libc::CPU_SETSIZE as usize) {
                changed |= libc::CPU_ISSET(c, &set);
                libc::CPU_CLR(c, &mut set);
            }
            changed
                && libc::CPU_COUNT(&set) > 0
                && libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = cpus;
        false
    }
}

#[cfg(target_os = "linux")]
thread_local! {
    /// The calling thread's affinity mask before [`configure_thread`] pinned it.
    static MASK_BEFORE_PIN: std::cell::Cell<Option<libc::cpu_set_t>> =
        const { std::cell::Cell::new(None) };
}

/// Gives a thread pinned by [`configure_thread`] the affinity mask it had before, once its
/// loop is over (see the module docs). Returns whether the mask changed (`false` when the
/// thread was not pinned, the mask cannot be set, or off Linux).
pub fn release_thread() -> bool {
    #[cfg(target_os = "linux")]
    {
        let Some(set) = MASK_BEFORE_PIN.with(std::cell::Cell::take) else {
            return false;
        };
        // SAFETY: sched_setaffinity reads size_of::<cpu_set_t>() bytes of a mask that
        // sched_getaffinity filled; pid 0 is the calling thread.
        unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 }
    }
    #[cfg(not(target_os = "linux"))]
    false
}

/// Configures the calling thread; see the module docs. `cpu`: pin it there (the caller's
/// choice, [`crate::config::CpuPlacement::cpu_of`]).
pub fn configure_thread(priority: u32, cpu: Option<usize>) -> RtStatus {
    let mut status = RtStatus::default();
    #[cfg(target_os = "linux")]
    {
        if let Some(c) = cpu {
            pin_to_cpu(c, &mut status);
        }
        set_timer_slack(&mut status);
        if priority > 0 {
            enter_fifo(priority, &mut status);
            lock_memory(&mut status);
        }
    }
    #[cfg(not(target_os = "linux"))]
    if cpu.is_some() {
        status
            .warnings
            .push("CPU pinning is only set up on Linux".to_string());
    }
    #[cfg(not(target_os = "linux"))]
    if priority > 0 {
        status
            .warnings
            .push("real-time scheduling is only set up on Linux".to_string());
    }
    status
}

/// Pins the calling thread to CPU `c`, keeping its mask before for [`release_thread`]; a
/// refusal is a warning in `status`.
#[cfg(target_os = "linux")]
fn pin_to_cpu(c: usize, status: &mut RtStatus) {
    let before = thread_mask();
    if c < libc::CPU_SETSIZE as usize {
        // SAFETY: a zeroed cpu_set_t is a valid empty set, `c` is below CPU_SETSIZE,
        // and sched_setaffinity reads size_of::<cpu_set_t>() bytes; pid 0 is the
        // calling thread.
        let r = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(c, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if r == 0 {
            status.cpu = Some(c);
            MASK_BEFORE_PIN.with(|m| m.set(before));
        } else {
            status.warnings.push(format!(
                "CPU {c}: {} (running unpinned)",
                std::io::Error::last_os_error()
            ));
        }
    } else {
        status.warnings.push(format!(
            "CPU {c}: beyond this system's CPU set (running unpinned)"
        ));
    }
}

/// Sets the calling thread's timer slack to 1 ns; a refusal is a warning in `status`.
#[cfg(target_os = "linux")]
fn set_timer_slack(status: &mut RtStatus) {
    // SAFETY: prctl(PR_SET_TIMERSLACK, ns) only changes the calling thread's timer slack.
    let r = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
    if r != 0 {
        status
            .warnings
            .push(format!("timer slack: {}", std::io::Error::last_os_error()));
    }
}

/// Puts the calling thread under `SCHED_FIFO` at `priority` (at most 99); a refusal is a
/// warning in `status`.
#[cfg(target_os = "linux")]
fn enter_fifo(priority: u32, status: &mut RtStatus) {
    let param = libc::sched_param {
        sched_priority: priority.min(99) as libc::c_int,
    };
    // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r == 0 {
        status.fifo_priority = priority.min(99);
    } else {
        status.warnings.push(format!(
            "SCHED_FIFO {priority}: {} (running with normal scheduling)",
            std::io::Error::last_os_error()
        ));
    }
}

/// Locks the process's current pages in memory; a refusal is a warning in `status`.
#[cfg(target_os = "linux")]
fn lock_memory(status: &mut RtStatus) {
    // Current pages only: with MCL_FUTURE a later allocation past RLIMIT_MEMLOCK
    // would fail instead of just being unlocked.
    // SAFETY: mlockall takes flags only.
    let r = unsafe { libc::mlockall(libc::MCL_CURRENT) };
    if r == 0 {
        status.memory_locked = true;
    } else {
        status
            .warnings
            .push(format!("mlockall: {}", std::io::Error::last_os_error()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CPUs of the calling thread's affinity mask (Linux).
    #[cfg(target_os = "linux")]
    fn allowed() -> Vec<usize> {
        cpus_of(&thread_mask().expect("the affinity mask")).collect()
    }

    /// A thread keeps off the CPUs named while another is left, and is not left without one.
    /// On threads of its own (the mask is per thread): the test harness's are untouched.
    #[cfg(target_os = "linux")]
    #[test]
    fn avoid_cpus_keeps_off_the_named_cpus_but_never_all() {
        std::thread::spawn(|| {
            let before = allowed();
            // All of them: refused, nothing changes.
            assert!(!avoid_cpus(&before));
            assert_eq!(allowed(), before);
            // A CPU outside the mask (or the set): nothing to change.
            assert!(!avoid_cpus(&[libc::CPU_SETSIZE as usize + 3]));
            if before.len() >= 2 {
                let last = *before.last().expect("a CPU");
                assert!(avoid_cpus(&[last]));
                let after = allowed();
                assert_eq!(after, before[..before.len() - 1]);
                // A thread started now inherits the mask.
                let child = std::thread::spawn(allowed).join().expect("child");
                assert_eq!(child, after);
            }
        })
        .join()
        .expect("the test's thread");
    }

    /// A pinned thread gets its mask back from `release_thread`, once; an unpinned one has
    /// nothing to give back. On a thread of its own, as above.
    #[cfg(target_os = "linux")]
    #[test]
    fn release_thread_gives_a_pinned_thread_its_cpus_back() {
        std::thread::spawn(|| {
            let before = allowed();
            assert!(!release_thread(), "not pinned yet: nothing to release");
            let last = *before.last().expect("a CPU");
            let status = configure_thread(0, Some(last));
            assert_eq!(status.cpu, Some(last), "{:?}", status.warnings);
            assert_eq!(allowed(), vec![last]);
            assert!(release_thread());
            assert_eq!(allowed(), before);
            assert!(!release_thread(), "released already");
            assert_eq!(allowed(), before);
        })
        .join()
        .expect("the test's thread");
    }
}
