//! Generic pieces every process uses and that know nothing of robots: the counting allocator
//! and the per-tick allocation meter ([`alloc`]), latency percentiles ([`stats`]), real-time
//! thread setup ([`rt`]), a role's `main` and atomic JSON files ([`process`]). A leaf layer:
//! it imports nothing of the crate.

pub mod alloc;
pub mod process;
pub mod rt;
pub mod stats;

pub use alloc::{AllocMeter, AllocReport, CountingAlloc, is_installed, thread_allocations};
pub use process::{role_main, write_json};
pub use rt::{RtStatus, configure_thread};
pub use stats::{LatencyHistogram, Percentiles};
