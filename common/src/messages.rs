//! messages (in progress)
