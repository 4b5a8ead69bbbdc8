//! Exclusive use of an instance: one lock file per instance and role (`launch`, `plant`,
//! `controller`), held with `flock(2)` for the life of the process. The kernel releases it
//! when the process ends, however it ends (kill -9 included), so a lock is never stale; two
//! processes taking the same one race safely: exactly one gets it, the other is told who holds
//! it.
//!
//! The files live in `$XDG_RUNTIME_DIR`, else the temp dir: `tol-<instance>-<role>.lock`,
//! holding the pid of the process that has it.

use anyhow::{Context, Result, bail};
use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::path::PathBuf;

/// A held instance lock (released on drop).
#[derive(Debug)]
pub struct InstanceLock {
    file: File,
    path: PathBuf,
}

/// Where the lock files go.
fn lock_dir() -> PathBuf {
    std::env::var_os("XDG_RUNTIME_DIR")
        .map(PathBuf::from)
        .filter(|d| d.is_dir())
        .unwrap_or_else(std::env::temp_dir)
}

/// The lock file of `role` on `instance`.
pub fn lock_path(instance: &str, role: &str) -> PathBuf {
    lock_dir().join(format!("tol-{instance}-{role}.lock"))
}

impl InstanceLock {
    /// Takes the lock of `role` on `instance`, or fails naming the process that holds it.
    pub fn acquire(instance: &str, role: &str) -> Result<Self> {
        let path = lock_path(instance, role);
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("opening the instance lock {}", path.display()))?;
        // SAFETY: flock(2) on a file descriptor this function owns.
        let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if r != 0 {
            let err = std::io::Error::last_os_error();
            if err.raw_os_error() == Some(libc::EWOULDBLOCK) {
                // The holder writes its pid just after taking the lock: a lock taken a moment
                // ago may not show it yet (seen in the two-launches test), so look again for
                // up to 50 ms.
                let mut holder = String::new();
                for _ in 0..50 {
                    holder.clear();
                    let _ = file.rewind();
                    let _ = file.read_to_string(&mut holder);
                    if !holder.trim().is_empty() {
                        break;
                    }
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                let holder = holder.trim();
                let who = if holder.is_empty() {
                    "another process".to_string()
                } else {
                    format!("pid {holder}")
                };
                bail!(
                    "instance `{instance}` already has a {role} ({who}, lock {}): another \
                     launch? choose another with --instance NAME",
                    path.display()
                );
            }
            return Err(err).with_context(|| format!("locking {}", path.display()));
        }
        file.set_len(0)?;
        file.rewind()?;
        write!(file, "{}", std::process::id())?;
        file.flush()?;
        Ok(Self { file, path })
    }

    /// Whether `role` on `instance` is free right now (taken and released at once).
    pub fn check_free(instance: &str, role: &str) -> Result<()> {
        Self::acquire(instance, role).map(drop)
    }

    /// The lock file.
    pub fn path(&self) -> &std::path::Path {
        &self.path
    }
}

impl Drop for InstanceLock {
    fn drop(&mut self) {
        // The lock goes with the descriptor; emptying the file only tidies the pid away.
        let _ = self.file.set_len(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_with_the_first_ones_pid() {
        let instance = format!("lock-test-{}", std::process::id());
        let first = InstanceLock::acquire(&instance, "plant").expect("free lock");
        let err = InstanceLock::acquire(&instance, "plant").expect_err("held lock");
        let text = format!("{err:#}");
        assert!(text.contains(&std::process::id().to_string()), "{text}");
        assert!(text.contains("--instance"), "{text}");
        InstanceLock::check_free(&instance, "controller").expect("another role is free");
        drop(first);
        InstanceLock::check_free(&instance, "plant").expect("released on drop");
        let _ = std::fs::remove_file(lock_path(&instance, "plant"));
        let _ = std::fs::remove_file(lock_path(&instance, "controller"));
    }
}
