//! A launch's doorbell: one futex word per wake-up service, in a page of shared memory that
//! the launcher creates and hands to the plant and the controller it starts.
//!
//! iceoryx2's event (a Unix datagram socket in 0.10) costs a blocking wait seven system
//! calls (`fcntl` toggles, `setsockopt` for the timeout, `recvfrom` to drain) and the
//! notifier one `sendto`, where a futex costs a wait one system call and its round trip
//! between two processes on one CPU about a third of the socket's (`BENCHMARKS.md`).
//! In lockstep every tick is such a round trip.
//! So the processes of one launch ring a futex as well: [`notify`](super::wait) bumps the
//! service's word after iceoryx2's notification and wakes the word's waiters (one `futex`
//! call, only when someone waits), and a blocking wait of a process that holds the doorbell
//! sleeps on the word (one `futex` call) instead of on the listener. The data still goes
//! through iceoryx2 alone; the doorbell only says "look again".
//!
//! - Correct against lost wake-ups: a waiter reads the word *before* it checks for data,
//!   registers as a waiter, and sleeps only while the word still holds what it read (the
//!   kernel compares atomically); a notifier bumps the word after sending and then reads the
//!   waiter count (both sequentially consistent), so either the waiter sees the new value or
//!   the notifier sees the waiter. A process killed while it sleeps leaves the waiter count
//!   one too high: later rings make a `futex` call that wakes nobody (about a microsecond),
//!   nothing worse.
//! - Who holds it: the launcher creates it (an anonymous `memfd`, one page) only when it
//!   starts both the plant and the controller on this host, and passes its descriptor to
//!   them (inherited, its number in [`DOORBELL_ENV`]); each maps it and closes the
//!   descriptor, so nothing is left behind, in `/dev/shm` or elsewhere, once they exit. A
//!   plant or controller started on its own (a user's driver, a bridge to another host)
//!   has none and waits on iceoryx2's event, which every notifier still sends: the two kinds
//!   of peer meet. A listener of a process with the doorbell stays open but undrained, and
//!   iceoryx2's notifier coalesces notifications to an undrained listener (one `sendto`,
//!   then atomics).
//! - A wait sleeps at most [`BELL_SLICE`] at a time, so a stop request (SIGINT / SIGTERM)
//!   is noticed within it even if no notification comes. The same bound holds for a peer
//!   outside the launch that notifies through iceoryx2 alone (say a second controller
//!   started by hand against a launch's plant, which the launcher does not do): a process
//!   with the doorbell hears it at the end of the slice, 20 ms late, not at once.
//! - The reports say which wake-up each process used (`loop.wake` in the summary, the
//!   `wake-ups` line of the figures, and each process's start line).
//! - `ipc.doorbell = false` turns it off (the launcher then creates none).
//!
//! Unsafe code: the mapping (`mmap` of a descriptor checked to be a doorbell: its size and a
//! magic number) and the `futex` system calls on words inside it.

use core::fmt;
use core::ptr::NonNull;
use core::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use core::time::Duration;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::sync::OnceLock;

use super::kind::ServiceKind;

/// The environment variable that carries the inherited descriptor's number to a child.
pub const DOORBELL_ENV: &str = "TOL_DOORBELL_FD";

/// Longest single sleep on a doorbell word.
pub const BELL_SLICE: Duration = Duration::from_millis(20);

/// Size of the shared page.
const PAGE: usize = 4096;

/// Written by the creator at the start of the page; a mapping without it is refused.
const MAGIC: u64 = 0x746f_6c2d_6265_6c6c; // "tol-bell"

/// One word and its waiter count, on a cache line of its own.
#[repr(C, align(64))]
struct Word {
    seq: AtomicU32,
    waiters: AtomicU32,
}

/// The page's layout.
#[repr(C)]
struct Page {
    magic: AtomicU64,
    words: [Word; 2],
}

const _: () = assert!(core::mem::size_of::<Page>() <= PAGE);

/// What went wrong making, or taking over, a doorbell.
#[derive(Debug, thiserror::Error)]
pub enum DoorbellError {
    /// A system call failed while creating or mapping it.
    #[error("the wake-up doorbell: {step}: {source}")]
    Os {
        /// What was being done.
        step: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// `$TOL_DOORBELL_FD` does not name a doorbell.
    #[error(
        "{DOORBELL_ENV}={value}: {detail} (the launcher sets it for the plant and the \
         controller it starts; unset it to run this process on its own)"
    )]
    NotADoorbell {
        /// The variable's value.
        value: String,
        /// Why it was refused.
        detail: String,
    },
}

/// A mapped doorbell page. `Send + Sync`: only atomics are shared.
pub struct Doorbell {
    page: NonNull<Page>,
    /// The creator keeps its descriptor to pass it on; a child closes it once mapped.
    fd: Option<OwnedFd>,
}

// SAFETY: the mapping is only accessed through atomics and lives as long as the value.
unsafe impl Send for Doorbell {}
// SAFETY: as above; every access is an atomic operation or a futex call on an atomic word.
unsafe impl Sync for Doorbell {}

impl fmt::Debug for Doorbell {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Doorbell")
            .field("fd", &self.fd.as_ref().map(AsRawFd::as_raw_fd))
            .finish_non_exhaustive()
    }
}

fn os(step: &'static str) -> DoorbellError {
    DoorbellError::Os {
        step,
        source: std::io::Error::last_os_error(),
    }
}

/// Maps one page of `fd` read-write.
fn map(fd: RawFd) -> Result<NonNull<Page>, DoorbellError> {
    // SAFETY: a fresh shared mapping of one page of an open descriptor; no existing memory
    // is touched. The result is checked before use.
    let ptr = unsafe {
        libc::mmap(
            core::ptr::null_mut(),
            PAGE,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_SHARED,
            fd,
            0,
        )
    };
    if ptr == libc::MAP_FAILED {
        return Err(os("mapping the page"));
    }
    NonNull::new(ptr.cast::<Page>()).ok_or_else(|| os("mapping the page"))
}

impl Doorbell {
    /// A new doorbell (the launcher): an anonymous one-page `memfd`, mapped, its descriptor
    /// closed on `exec` except where [`Doorbell::fd`] is passed on explicitly.
    pub fn create() -> Result<Self, DoorbellError> {
        // SAFETY: the name is a NUL-terminated literal; the flags are valid.
        let raw = unsafe { libc::memfd_create(c"tol-doorbell".as_ptr(), libc::MFD_CLOEXEC) };
        if raw < 0 {
            return Err(os("memfd_create"));
        }
        // SAFETY: `raw` is a descriptor just returned to us and owned by nobody else.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };
        // SAFETY: `fd` is open; the length is a constant.
        if unsafe { libc::ftruncate(fd.as_raw_fd(), PAGE as libc::off_t) } != 0 {
            return Err(os("sizing the page"));
        }
        let page = map(fd.as_raw_fd())?;
        // SAFETY: the mapping is one page, zeroed by the kernel, aligned to a page.
        unsafe { page.as_ref() }
            .magic
            .store(MAGIC, Ordering::SeqCst);
        Ok(Self { page, fd: Some(fd) })
    }

    /// The descriptor to pass on to a child (`None` for a doorbell taken over from one).
    pub fn fd(&self) -> Option<RawFd> {
        self.fd.as_ref().map(AsRawFd::as_raw_fd)
    }

    /// The doorbell this process inherited (its descriptor's number in [`DOORBELL_ENV`]),
    /// mapped and its descriptor closed; `Ok(None)` without the variable. Refuses a number
    /// that is not an open one-page file carrying the doorbell's magic number.
    pub fn inherited() -> Result<Option<Self>, DoorbellError> {
        match std::env::var(DOORBELL_ENV) {
            Ok(value) => Self::from_env_value(&value).map(Some),
            Err(std::env::VarError::NotPresent) => Ok(None),
            Err(std::env::VarError::NotUnicode(v)) => Err(DoorbellError::NotADoorbell {
                value: v.to_string_lossy().into_owned(),
                detail: "not a descriptor number".to_owned(),
            }),
        }
    }

    fn from_env_value(value: &str) -> Result<Self, DoorbellError> {
        let refuse = |detail: String| DoorbellError::NotADoorbell {
            value: value.to_owned(),
            detail,
        };
        let raw: RawFd = value
            .trim()
            .parse()
            .ok()
            .filter(|fd| *fd > 2)
            .ok_or_else(|| refuse("not a descriptor number above 2".to_owned()))?;
        // SAFETY: `fstat` only writes into the zeroed struct; a closed descriptor fails.
        let mut st: libc::stat = unsafe { core::mem::zeroed() };
        if unsafe { libc::fstat(raw, &mut st) } != 0 {
            return Err(refuse(format!(
                "not an open descriptor ({})",
                std::io::Error::last_os_error()
            )));
        }
        if st.st_mode & libc::S_IFMT != libc::S_IFREG || st.st_size != PAGE as libc::off_t {
            return Err(refuse(format!(
                "not a doorbell (a regular file of {PAGE} bytes; this one: mode {:o}, {} bytes)",
                st.st_mode, st.st_size
            )));
        }
        let page = map(raw).map_err(|e| refuse(e.to_string()))?;
        // SAFETY: the descriptor was checked to be open and a doorbell-sized file, and this
        // process was told to take it over; nothing else in it uses the number.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };
        drop(fd);
        let bell = Self { page, fd: None };
        if bell.page().magic.load(Ordering::SeqCst) != MAGIC {
            return Err(refuse("no doorbell's magic number in it".to_owned()));
        }
        Ok(bell)
    }

    fn page(&self) -> &Page {
        // SAFETY: the mapping lives as long as `self` and holds a `Page` (size checked).
        unsafe { self.page.as_ref() }
    }

    fn word(&self, service: ServiceKind) -> Option<&Word> {
        let words = &self.page().words;
        match service {
            ServiceKind::PlantWake => Some(&words[0]),
            ServiceKind::ControllerWake => Some(&words[1]),
            _ => None,
        }
    }

    /// The word of `service` now (`None`: not a wake-up service). Read it before checking
    /// for data, and pass it to [`Doorbell::wait`].
    pub fn seq(&self, service: ServiceKind) -> Option<u32> {
        self.word(service).map(|w| w.seq.load(Ordering::SeqCst))
    }

    /// Rings `service`'s word: bumps it and wakes its waiters, if any (one `futex` call then,
    /// none otherwise). Allocation-free.
    pub fn ring(&self, service: ServiceKind) {
        let Some(w) = self.word(service) else { return };
        w.seq.fetch_add(1, Ordering::SeqCst);
        if w.waiters.load(Ordering::SeqCst) > 0 {
            // SAFETY: a FUTEX_WAKE on an aligned word of a live shared mapping; it does not
            // touch memory.
            unsafe {
                libc::syscall(
                    libc::SYS_futex,
                    w.seq.as_ptr(),
                    libc::FUTEX_WAKE,
                    i32::MAX,
                    core::ptr::null::<libc::timespec>(),
                    core::ptr::null::<u32>(),
                    0,
                );
            }
        }
    }

    /// Sleeps while `service`'s word still reads `seen`, at most `timeout` (capped at
    /// [`BELL_SLICE`]); returns on a ring, a signal, the timeout, or at once if the word moved.
    /// The caller checks for data again either way. Allocation-free.
    pub fn wait(&self, service: ServiceKind, seen: u32, timeout: Duration) {
        let Some(w) = self.word(service) else { return };
        let timeout = timeout.min(BELL_SLICE);
        let ts = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        w.waiters.fetch_add(1, Ordering::SeqCst);
        if w.seq.load(Ordering::SeqCst) == seen {
            // SAFETY: a FUTEX_WAIT on an aligned word of a live shared mapping with a valid
            // relative timeout; the kernel only reads the word.
            unsafe {
                libc::syscall(
                    libc::SYS_futex,
                    w.seq.as_ptr(),
                    libc::FUTEX_WAIT,
                    seen,
                    &ts as *const libc::timespec,
                    core::ptr::null::<u32>(),
                    0,
                );
            }
        }
        w.waiters.fetch_sub(1, Ordering::SeqCst);
    }
}

impl Drop for Doorbell {
    fn drop(&mut self) {
        // SAFETY: the page was mapped by `map` with this length and is not used after drop.
        unsafe {
            libc::munmap(self.page.as_ptr().cast(), PAGE);
        }
    }
}

static INSTALLED: OnceLock<Doorbell> = OnceLock::new();

/// Makes `bell` this process's doorbell: every wake-up notification rings it and every
/// blocking wait sleeps on it ([`installed`]). Once per process; a second call gives `bell`
/// back.
pub fn install(bell: Doorbell) -> Result<(), Doorbell> {
    INSTALLED.set(bell)
}

/// Installs the doorbell this process inherited ([`Doorbell::inherited`]), if any; whether
/// this process now holds one (`false` without [`DOORBELL_ENV`]). The plant and the
/// controller call it before opening their ports.
pub fn install_inherited() -> Result<bool, DoorbellError> {
    if let Some(bell) = Doorbell::inherited()? {
        // A second doorbell in one process (never, in the binaries) is dropped: the first
        // stays in use.
        let _ = install(bell);
    }
    Ok(installed().is_some())
}

/// This process's doorbell, created and installed if it has none (a launcher, or a benchmark
/// playing one), and the descriptor to pass on to children ([`pass_to`]); `Ok(None)` if the
/// installed one was inherited (it has no descriptor to pass on).
pub fn install_new() -> Result<Option<RawFd>, DoorbellError> {
    if installed().is_none() {
        // Another thread installing one first leaves that one in place: either is fine.
        let _ = install(Doorbell::create()?);
    }
    Ok(installed().and_then(Doorbell::fd))
}

/// Makes the child `cmd` will start inherit the doorbell descriptor `fd` (created
/// close-on-exec: cleared in the child before `exec`) and find its number in
/// [`DOORBELL_ENV`].
pub fn pass_to(cmd: &mut std::process::Command, fd: RawFd) {
    use std::os::unix::process::CommandExt as _;
    cmd.env(DOORBELL_ENV, fd.to_string());
    // SAFETY: the closure runs in the forked child before exec and only makes the
    // async-signal-safe fcntl call that clears close-on-exec of the descriptor.
    unsafe {
        cmd.pre_exec(move || {
            if libc::fcntl(fd, libc::F_SETFD, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

/// This process's doorbell, if one was installed.
#[inline]
pub fn installed() -> Option<&'static Doorbell> {
    INSTALLED.get()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;
    use std::time::Instant;

    #[test]
    fn a_ring_wakes_a_sleeper_and_a_missed_ring_is_not_lost() {
        let bell = Arc::new(Doorbell::create().expect("doorbell"));
        let s = ServiceKind::PlantWake;
        // A ring between reading the word and sleeping: the sleep returns at once.
        let seen = bell.seq(s).expect("a wake service");
        bell.ring(s);
        let t = Instant::now();
        bell.wait(s, seen, Duration::from_secs(5));
        assert!(t.elapsed() < Duration::from_secs(1), "{:?}", t.elapsed());
        // A sleeper is woken by a ring from another thread, long before its timeout.
        let flag = Arc::new(AtomicBool::new(false));
        let (b2, f2) = (Arc::clone(&bell), Arc::clone(&flag));
        let seen = bell.seq(s).expect("a wake service");
        let waker = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            f2.store(true, Ordering::SeqCst);
            b2.ring(s);
        });
        let t = Instant::now();
        while !flag.load(Ordering::SeqCst) && t.elapsed() < Duration::from_secs(5) {
            bell.wait(s, seen, Duration::from_secs(5));
        }
        waker.join().expect("waker");
        assert!(flag.load(Ordering::SeqCst));
        assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
        // The other word did not move; a non-wake service has no word.
        assert_eq!(bell.seq(ServiceKind::ControllerWake), Some(0));
        assert_eq!(bell.seq(ServiceKind::State), None);
    }

    #[test]
    fn an_unrung_wait_ends_at_its_timeout() {
        let bell = Doorbell::create().expect("doorbell");
        let s = ServiceKind::ControllerWake;
        let seen = bell.seq(s).expect("a wake service");
        let t = Instant::now();
        bell.wait(s, seen, Duration::from_millis(5));
        let waited = t.elapsed();
        assert!(waited >= Duration::from_millis(5), "{waited:?}");
        // Capped at the slice whatever the timeout asked for.
        let t = Instant::now();
        bell.wait(s, seen, Duration::from_secs(60));
        assert!(t.elapsed() >= BELL_SLICE && t.elapsed() < Duration::from_secs(10));
    }

    #[test]
    fn a_descriptor_that_is_not_a_doorbell_is_refused_by_name() {
        for (value, says) in [
            ("abc", "not a descriptor number"),
            ("1", "not a descriptor number"),
            ("987654", "not an open descriptor"),
        ] {
            let e = Doorbell::from_env_value(value)
                .expect_err(value)
                .to_string();
            assert!(
                e.contains(DOORBELL_ENV) && e.contains(value) && e.contains(says),
                "{e}"
            );
        }
        // An open file of another size, and one of the right size without the magic number.
        let dir = std::env::temp_dir().join(format!("tol-bell-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        for (len, says) in [(10u64, "not a doorbell"), (PAGE as u64, "magic")] {
            let path = dir.join(format!("f{len}"));
            let f = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(true)
                .open(&path)
                .expect("temp file");
            f.set_len(len).expect("size");
            // Duplicated: a refused descriptor may or may not have been closed.
            // SAFETY: `dup` of an open descriptor.
            let raw = unsafe { libc::dup(f.as_raw_fd()) };
            let e = Doorbell::from_env_value(&raw.to_string())
                .expect_err("refused")
                .to_string();
            assert!(e.contains(says), "{e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
        // A real doorbell's descriptor is taken over, and its page is the creator's.
        let made = Doorbell::create().expect("doorbell");
        // SAFETY: `dup` of an open descriptor.
        let raw = unsafe { libc::dup(made.fd().expect("creator's fd")) };
        let taken = Doorbell::from_env_value(&raw.to_string()).expect("a doorbell");
        made.ring(ServiceKind::PlantWake);
        assert_eq!(taken.seq(ServiceKind::PlantWake), Some(1));
        assert_eq!(taken.fd(), None);
    }
}
