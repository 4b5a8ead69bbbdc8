//! [`IpcService`]: the iceoryx2 service variant every port of this project is built on.
//!
//! It is iceoryx2's `ipc::Service` (the same static and dynamic storage, shared memory,
//! zero-copy connections, request-response and node monitoring) with one concept swapped:
//! events (the wake-up services `wake/controller` and `wake/plant`) are iceoryx2's
//! semaphore trigger (`SemaphoreShmCountingBitSet`: a process-shared POSIX semaphore in the
//! event's shared memory, that is a futex) instead of its default Unix datagram socket
//! (`UnixDatagramShmCountingBitSet`). A wake-up is then one `futex` wake and one `futex`
//! wait, where the socket costs a `sendto`, a blocking `recvfrom` and, on every wait,
//! switching the socket between blocking and non-blocking (two `fcntl` each way) and setting
//! its timeout (`setsockopt`).
//!
//! Measured on this VM (two processes on one CPU, an event there and one back, 20,000 round
//! trips, p50): 6.5-9.4 us against 19.6-27.3 us with the socket. It is what the plant and
//! the controller pay twice a tick in lockstep with event wake-ups (both on one CPU).
//!
//! What it costs: a peer must be built on this variant to take part in the wake-ups (every
//! process of this project is, through [`super::IpcNode`]). The publish-subscribe services
//! are the same as `ipc::Service`'s: an observer on iceoryx2's default variant (the Python
//! client of `tests/clients/observe_state.py`) reads `observe/state` as before. A semaphore
//! has no file descriptor, so these listeners cannot be attached to an iceoryx2 `WaitSet`
//! (nothing here uses one: the waits are timed waits, see [`super::wait`]).

use core::fmt::Debug;
use iceoryx2::service::internal::ServiceInternal;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::{
    arc_sync_policy, bag, dynamic_storage, event, hash, monitoring, reactor,
    resizable_shared_memory, serialize, shared_memory, static_storage, zero_copy_connection,
};

/// iceoryx2's inter-process service with the semaphore (futex) event: see the module docs.
#[derive(Debug, Clone)]
pub struct IpcService {}

impl iceoryx2::service::Service for IpcService {
    type StaticStorage = static_storage::recommended::Ipc;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = zero_copy_connection::recommended::Ipc;
    /// The one difference from `ipc::Service` (`event::recommended::Ipc`, the socket).
    type Event = event::SemaphoreShmCountingBitSet;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl ServiceInternal<IpcService> for IpcService {}
