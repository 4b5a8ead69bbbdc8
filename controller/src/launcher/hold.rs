//! The services both children open, created by the launcher before its children start and
//! held by a thread of its own until they have ended ([`common::ipc::InstanceServices`]).
//!
//! Why: the plant and the controller open the same services at the same time when they
//! start, and the first to find a service half-created by the other sleeps 25 ms before it
//! looks again (iceoryx2's `IO_TICK_TIME`), which delays a lockstep launch's first tick by
//! 25-30 ms in about half the launches. With the services already there, the children only
//! open them.
//! The creation runs on this thread (with its own node: iceoryx2's ports are not `Send`)
//! beside the launcher's checks and the experiment's build; the children are spawned about
//! 3 ms later than without it (median 18 against 15 ms), which the children's shorter
//! start-up makes up: the same median first tick (40.3 ms), without the tail.

use anyhow::{Context, Result, anyhow};
use common::ipc::{self, InstanceServices};
use std::sync::mpsc;
use std::thread::JoinHandle;

/// A thread holding the services of one instance (see the module docs).
pub(super) struct ServiceHold {
    instance: String,
    ready: Option<mpsc::Receiver<Result<bool, String>>>,
    release: Option<mpsc::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl ServiceHold {
    /// Starts creating (or opening) the services of `instance` on a new thread; returns at
    /// once ([`ServiceHold::ready`] waits for them).
    pub(super) fn start(instance: &str) -> Result<Self> {
        let (ready_tx, ready) = mpsc::channel();
        let (release, release_rx) = mpsc::channel::<()>();
        let name = format!("tol-launch-hold-{}", std::process::id());
        let inst = instance.to_string();
        let thread = std::thread::Builder::new()
            .name("service-hold".to_string())
            .spawn(move || {
                let held = ipc::make_node(&name).and_then(|node| {
                    // A dead plant's server must not count as serving.
                    let _ = ipc::cleanup_dead_nodes();
                    let services = InstanceServices::open(&node, &inst)?;
                    Ok((services, node))
                });
                let (services, node) = match held {
                    Ok(h) => h,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e.to_string()));
                        return;
                    }
                };
                let _ = ready_tx.send(Ok(services.plant_serving()));
                // Until released (or the launcher is gone): a closed channel ends the wait.
                let _ = release_rx.recv();
                drop(services);
                drop(node);
            })
            .context("starting the thread that creates the instance's services")?;
        Ok(Self {
            instance: instance.to_string(),
            ready: Some(ready),
            release: Some(release),
            thread: Some(thread),
        })
    }

    /// Waits until the services exist; whether a plant served the instance already when
    /// they were opened. The error names the instance and what failed.
    pub(super) fn ready(&mut self) -> Result<bool> {
        let Some(ready) = self.ready.take() else {
            return Ok(false);
        };
        let outcome = ready
            .recv()
            .unwrap_or_else(|_| Err("the thread ended without a word".to_string()));
        outcome.map_err(|e| anyhow!("creating the services of instance `{}`: {e}", self.instance))
    }

    /// Lets the thread drop the services (they live on while the children hold them) and
    /// returns at once; the thread is joined when this is dropped.
    pub(super) fn release(&mut self) {
        self.release.take();
    }
}

impl Drop for ServiceHold {
    fn drop(&mut self) {
        self.release.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::service::port_factory::PortFactory as _;

    /// The services exist while held and are gone once released and joined: a node that
    /// opens the state service meanwhile sees the holder among its nodes.
    #[test]
    fn the_services_exist_while_held_and_are_gone_after() {
        let instance = format!("hold-test-{}", std::process::id());
        let mut hold = ServiceHold::start(&instance).expect("thread");
        assert!(!hold.ready().expect("the services"), "no plant serves");
        let node =
            ipc::make_node(&format!("hold-test-probe-{}", std::process::id())).expect("node");
        {
            let state = ipc::state_service(&node, &instance).expect("state opens");
            let mut nodes = 0;
            state
                .nodes(|_| {
                    nodes += 1;
                    iceoryx2::prelude::CallbackProgression::Continue
                })
                .expect("nodes");
            assert_eq!(nodes, 2, "the holder and this probe");
        }
        hold.release();
        drop(hold);
        // Only this probe's node is left: the state service no longer exists.
        let exists = <iceoryx2::prelude::ipc::Service as iceoryx2::service::Service>::does_exist(
            &ipc::service_name(&instance, common::ipc::ServiceKind::State).expect("name"),
            ipc::ipc_config().expect("config"),
            iceoryx2::prelude::MessagingPattern::PublishSubscribe,
        );
        assert!(matches!(exists, Ok(false)), "{exists:?}");
    }
}
