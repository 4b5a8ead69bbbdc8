//! The per-tick mechanics every port uses: waiting in either [`WakeMode`], taking the newest
//! sample, publishing a copy, notifying the peer. Allocation-free. With this process's
//! [`doorbell`](super::doorbell) installed, a notification also rings its word and a blocking
//! wait sleeps on the word instead of iceoryx2's listener.

use super::doorbell;
use super::error::IpcError;
use super::kind::ServiceKind;
use super::services::MAX_WAIT_SLICE;
use crate::config::WakeMode;
use core::fmt;
use core::time::Duration;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{EventId, ipc};
use iceoryx2_bb_posix::signal::SignalHandler;
use std::time::Instant;

/// Busy-poll iterations between two `sched_yield` calls of a spinning wait.
const SPINS_PER_YIELD: u32 = 64;

/// A stretch of wall time in which a wait busy-polls whatever its [`WakeMode`]: the
/// controller in realtime knows when the next sample is due and spins only around then
/// (`ipc.controller_spin_ahead_us`), after sleeping to the window's start
/// ([`SpinWindow::sleep_to_start`]). Outside the window the mode applies (a late sample is
/// met by the event).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SpinWindow {
    /// Start of the busy-poll.
    pub from: Instant,
    /// End of the busy-poll (exclusive).
    pub until: Instant,
}

impl SpinWindow {
    /// The window from `lead` before `due` to `lead` after it (`None` if `lead` is zero, or
    /// `due` is too close to the clock's origin to go back that far).
    pub fn around(due: Instant, lead: Duration) -> Option<Self> {
        if lead.is_zero() {
            return None;
        }
        Some(Self {
            from: due.checked_sub(lead)?,
            until: due.checked_add(lead)?,
        })
    }

    /// Sleeps until the window starts (at once inside or after it). A `nanosleep`, which
    /// oversleeps by the timer slack: an event wait with a timeout can oversleep by
    /// milliseconds (it ends with the next notification, not at its timeout). A
    /// sample that comes before the window waits for it.
    pub fn sleep_to_start(&self) {
        let now = Instant::now();
        if now < self.from {
            std::thread::sleep(self.from - now);
        }
    }

    /// Whether `now` falls in the window.
    fn contains(&self, now: Instant) -> bool {
        self.from <= now && now < self.until
    }
}

/// One check of a wait loop.
pub(super) enum Poll<T> {
    /// Data arrived: return it.
    Ready(T),
    /// Stop waiting early without data.
    Stop,
    /// Nothing yet.
    Pending,
}

/// Waits until `poll` is not pending or `timeout` has passed (`None` on timeout or stop),
/// busy-polling in `spin` whatever the mode. Allocates nothing.
pub(super) fn wait_until<T>(
    mode: WakeMode,
    timeout: Duration,
    spin: Option<SpinWindow>,
    listener: &Listener<ipc::Service>,
    wake_service: ServiceKind,
    mut poll: impl FnMut() -> Result<Poll<T>, IpcError>,
) -> Result<Option<T>, IpcError> {
    // `None`: a timeout too large to represent, i.e. wait forever.
    let deadline = Instant::now().checked_add(timeout);
    let bell = doorbell::installed();
    let mut spins = 0u32;
    loop {
        // Read before the check for data: a ring after it ends the sleep below at once.
        let seen = bell.and_then(|b| b.seq(wake_service));
        match poll()? {
            Poll::Ready(value) => return Ok(Some(value)),
            Poll::Stop => return Ok(None),
            Poll::Pending => {}
        }
        let now = Instant::now();
        let remaining = match deadline {
            Some(d) => d.saturating_duration_since(now),
            None => MAX_WAIT_SLICE,
        };
        if remaining.is_zero() {
            return Ok(None);
        }
        let spinning = mode == WakeMode::Spin || spin.is_some_and(|w| w.contains(now));
        check_termination(spinning, &mut spins, wake_service)?;
        if spinning {
            spin_pause(spins);
            continue;
        }
        if let (Some(bell), Some(seen)) = (bell, seen) {
            bell.wait(wake_service, seen, remaining);
            continue;
        }
        listener_wait(listener, wake_service, remaining)?;
    }
}

/// SIGINT / SIGTERM while waiting (the flag iceoryx2's handler sets; an atomic swap, no
/// syscall): a waiting process answers a stop within a slice, not after its timeout. Read at
/// every pass of a sleeping wait and every 4096th of a spinning one (counted in `spins`).
/// Reading clears the flag, so the caller latches `Interrupted`.
fn check_termination(
    spinning: bool,
    spins: &mut u32,
    wake_service: ServiceKind,
) -> Result<(), IpcError> {
    let check = if spinning {
        *spins = spins.wrapping_add(1);
        spins.is_multiple_of(4096)
    } else {
        true
    };
    if check && SignalHandler::termination_requested() {
        return Err(IpcError::Interrupted {
            service: wake_service,
        });
    }
    Ok(())
}

/// One pass of a spinning wait: a spin-loop hint, or every [`SPINS_PER_YIELD`] passes a
/// yield of the core.
fn spin_pause(spins: u32) {
    // Spin, but hand the core over now and then: with both sides spinning on a
    // two-core machine, a third runnable thread (a log forwarder, the telemetry)
    // would otherwise preempt one spinner for a whole time slice while the other
    // spins for nothing (stalls of 100 ms were measured).
    if spins.is_multiple_of(SPINS_PER_YIELD) {
        std::thread::yield_now();
    } else {
        core::hint::spin_loop();
    }
}

/// Sleeps on iceoryx2's `listener` until a notification or `remaining` (at most a
/// [`MAX_WAIT_SLICE`]) has passed.
fn listener_wait(
    listener: &Listener<ipc::Service>,
    wake_service: ServiceKind,
    remaining: Duration,
) -> Result<(), IpcError> {
    match listener.timed_wait(|_| {}, remaining.min(MAX_WAIT_SLICE)) {
        Ok(_) => Ok(()),
        Err(ListenerWaitError::InterruptSignal) => Err(IpcError::Interrupted {
            service: wake_service,
        }),
        Err(source) => Err(IpcError::Wait {
            service: wake_service,
            source,
        }),
    }
}

/// Receives every queued sample and returns a copy of the last (newest) one.
pub(super) fn newest<T>(
    subscriber: &Subscriber<ipc::Service, T, ()>,
    service: ServiceKind,
) -> Result<Option<T>, IpcError>
where
    T: Copy + fmt::Debug + iceoryx2::prelude::ZeroCopySend,
{
    let mut newest = None;
    while let Some(sample) = subscriber
        .receive()
        .map_err(|source| IpcError::Receive { service, source })?
    {
        newest = Some(*sample.payload());
    }
    Ok(newest)
}

/// Sends a copy of `value` through a loaned shared-memory sample (no heap allocation).
pub(super) fn publish<T>(
    publisher: &Publisher<ipc::Service, T, ()>,
    service: ServiceKind,
    value: T,
) -> Result<(), IpcError>
where
    T: fmt::Debug + iceoryx2::prelude::ZeroCopySend,
{
    let sample = publisher
        .loan_uninit()
        .map_err(|source| IpcError::Loan { service, source })?;
    sample
        .write_payload(value)
        .send()
        .map_err(|source| IpcError::Send { service, source })?;
    Ok(())
}

/// Notifies `service`'s listeners (iceoryx2) with `id`, then rings its doorbell word if
/// this process holds a doorbell.
pub(super) fn notify(
    notifier: &Notifier<ipc::Service>,
    service: ServiceKind,
    id: EventId,
) -> Result<(), IpcError> {
    notifier
        .notify_with_custom_event_id(id)
        .map_err(|source| IpcError::Notify { service, source })?;
    if let Some(bell) = doorbell::installed() {
        bell.ring(service);
    }
    Ok(())
}
