//! ipc (in progress)
