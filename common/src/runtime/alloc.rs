//! A counting global allocator, to check that the 1 kHz paths allocate nothing.
//!
//! Install it in a binary with
//! `#[global_allocator] static ALLOC: common::runtime::CountingAlloc = common::runtime::CountingAlloc;`
//! (the `plant`, `controller` and `launch` binaries do). It forwards to the system allocator
//! and counts allocations (`alloc`, `alloc_zeroed`, `realloc`; not frees) per thread, so a
//! control loop can read [`thread_allocations`] before and after a stretch of code and know
//! what that stretch allocated on its own thread, whatever other threads (the telemetry
//! logger, rerun) do meanwhile. Cost: one thread-local increment per allocation.
//!
//! Where the allocator is not installed (a library user, a test binary), [`is_installed`]
//! stays false and the counts stay zero: reports then say "not measured" rather than 0.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

/// The counting allocator (forwards to [`System`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAlloc;

thread_local! {
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

static INSTALLED: AtomicBool = AtomicBool::new(false);

#[inline]
fn count_one() {
    // Const-initialised, no destructor: touching it never allocates or recurses; after the
    // thread's TLS is gone `try_with` fails and the allocation is simply not counted.
    let _ = COUNT.try_with(|c| c.set(c.get() + 1));
    if !INSTALLED.load(Ordering::Relaxed) {
        INSTALLED.store(true, Ordering::Relaxed);
    }
}

// SAFETY: every method forwards to the system allocator with the caller's arguments; the
// bookkeeping touches only a thread-local `Cell` and an atomic, neither of which allocates.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: the caller upholds `GlobalAlloc::alloc`'s contract, which we pass on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        // SAFETY: as above; `ptr` was allocated by `System` through this allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations made so far by the calling thread (0 where [`CountingAlloc`] is not installed).
#[inline]
pub fn thread_allocations() -> u64 {
    COUNT.try_with(Cell::get).unwrap_or(0)
}

/// Whether [`CountingAlloc`] is the global allocator of this process (seen allocating).
pub fn is_installed() -> bool {
    INSTALLED.load(Ordering::Relaxed)
}

/// Allocation counts of a control loop, split between our code and the iceoryx2 calls.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct AllocReport {
    /// Whether the counting allocator was installed (false: the numbers mean nothing).
    pub measured: bool,
    /// Control-loop iterations (ticks) counted.
    pub ticks: u64,
    /// Allocations on the control thread during those ticks outside the iceoryx2 calls and
    /// outside the calls wrapped as `lib`: our process code.
    pub ours: u64,
    /// Allocations inside the calls wrapped with [`AllocMeter::lib`] (the controller wraps
    /// `common::sim::TrialController::step`: 0 with its default active-set torque allocation,
    /// one per tick with [`Allocation::Clarabel`](crate::sim::Allocation::Clarabel)).
    pub lib: u64,
    /// Allocations inside iceoryx2 send calls (publish / send_command; 0.10 allocates one
    /// small block per sample sent).
    pub ipc_send: u64,
    /// Samples sent during those ticks.
    pub sends: u64,
    /// Allocations inside the other iceoryx2 calls (receive, wait, serve).
    pub ipc_other: u64,
}

/// Measures one control loop: call [`AllocMeter::begin`] / [`AllocMeter::end`] around each
/// tick, and wrap every iceoryx2 call of the tick in [`AllocMeter::send`] or
/// [`AllocMeter::ipc`]. Allocation-free itself.
#[derive(Debug, Default)]
pub struct AllocMeter {
    report: AllocReport,
    start: Option<u64>,
    /// Allocations of the current tick inside wrapped (non-ours) calls.
    apart_in_tick: u64,
}

impl AllocMeter {
    /// A meter with nothing counted.
    pub fn new() -> Self {
        Self::default()
    }

    /// Start of a tick.
    #[inline]
    pub fn begin(&mut self) {
        self.start = Some(thread_allocations());
        self.apart_in_tick = 0;
    }

    /// End of a tick: what was not inside a wrapped call (iceoryx2, library) is ours.
    #[inline]
    pub fn end(&mut self) {
        if let Some(start) = self.start.take() {
            let total = thread_allocations().saturating_sub(start);
            self.report.ours += total.saturating_sub(self.apart_in_tick);
            self.report.ticks += 1;
        }
    }

    /// Forget the current tick (e.g. it also served a trial request).
    #[inline]
    pub fn discard(&mut self) {
        self.start = None;
    }

    /// Runs `f`; returns its result and, inside a tick window, its allocations (which are
    /// then not counted as ours).
    #[inline]
    fn apart<T>(&mut self, f: impl FnOnce() -> T) -> (T, Option<u64>) {
        let before = thread_allocations();
        let out = f();
        let n = thread_allocations().saturating_sub(before);
        if self.start.is_some() {
            self.apart_in_tick += n;
            (out, Some(n))
        } else {
            (out, None)
        }
    }

    /// Runs an iceoryx2 send call, counting its allocations apart.
    #[inline]
    pub fn send<T>(&mut self, f: impl FnOnce() -> T) -> T {
        let (out, n) = self.apart(f);
        if let Some(n) = n {
            self.report.ipc_send += n;
            self.report.sends += 1;
        }
        out
    }

    /// Runs a library call (not process glue), counting its allocations apart.
    #[inline]
    pub fn lib<T>(&mut self, f: impl FnOnce() -> T) -> T {
        let (out, n) = self.apart(f);
        self.report.lib += n.unwrap_or(0);
        out
    }

    /// Runs another iceoryx2 call, counting its allocations apart.
    #[inline]
    pub fn ipc<T>(&mut self, f: impl FnOnce() -> T) -> T {
        let (out, n) = self.apart(f);
        self.report.ipc_other += n.unwrap_or(0);
        out
    }

    /// The counts so far.
    pub fn report(&self) -> AllocReport {
        AllocReport {
            measured: is_installed(),
            ..self.report
        }
    }
}
