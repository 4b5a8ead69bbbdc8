//! A child process of the launcher (the plant, the controller, a bridge) and the threads that
//! forward its output, line by line with a prefix.

use anyhow::{Context, Result};
use common::errln;
use common::ipc::DOORBELL_ENV;
use std::io::{BufRead, BufReader, Read, Write};
use std::os::fd::RawFd;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How often the launcher looks at its children.
pub(super) const POLL: Duration = Duration::from_millis(2);

/// One child process and its output forwarders.
pub(super) struct ChildProc {
    name: String,
    child: Child,
    status: Option<ExitStatus>,
    forwarders: Vec<JoinHandle<()>>,
}

impl ChildProc {
    /// Starts `program args...`; with `doorbell`, the child inherits that descriptor (the
    /// launch's doorbell, `common::ipc::doorbell`) and finds its number in
    /// `$TOL_DOORBELL_FD`; without, the variable is removed from its environment.
    pub(super) fn spawn(
        name: &str,
        program: &(PathBuf, Vec<String>),
        args: &[String],
        raw_stdout: bool,
        doorbell: Option<RawFd>,
    ) -> Result<Self> {
        let mut cmd = Command::new(&program.0);
        cmd.args(&program.1)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        match doorbell {
            Some(fd) => common::ipc::doorbell::pass_to(&mut cmd, fd),
            None => {
                cmd.env_remove(DOORBELL_ENV);
            }
        }
        #[cfg(target_os = "linux")]
        {
            use std::os::unix::process::CommandExt as _;
            // SAFETY: the closure runs in the forked child before exec and only makes the
            // async-signal-safe prctl system call.
            unsafe {
                cmd.pre_exec(|| {
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM, 0, 0, 0);
                    Ok(())
                });
            }
        }
        let mut child = cmd
            .spawn()
            .with_context(|| format!("starting the {name} ({})", program.0.display()))?;
        let mut forwarders = Vec::new();
        let prefix = format!("[{name}] ");
        if let Some(out) = child.stdout.take() {
            let prefix = if raw_stdout {
                String::new()
            } else {
                prefix.clone()
            };
            forwarders.push(forward(out, prefix, false));
        }
        if let Some(err) = child.stderr.take() {
            forwarders.push(forward(err, prefix, true));
        }
        Ok(Self {
            name: name.to_string(),
            child,
            status: None,
            forwarders,
        })
    }

    pub(super) fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Whether it has exited (records the status).
    pub(super) fn exited(&mut self) -> Result<bool> {
        if self.status.is_none() {
            self.status = self
                .child
                .try_wait()
                .with_context(|| format!("waiting for the {}", self.name))?;
        }
        Ok(self.status.is_some())
    }

    pub(super) fn terminate(&self) {
        if let Ok(pid) = libc::pid_t::try_from(self.child.id()) {
            // SAFETY: kill(2) with a pid we spawned and have not reaped yet.
            unsafe {
                libc::kill(pid, libc::SIGTERM);
            }
        }
    }

    /// Waits up to `timeout` for it to exit, then kills it. Returns whether it had to be
    /// killed.
    pub(super) fn wait_or_kill(&mut self, timeout: Duration) -> Result<bool> {
        if !self.wait_for(timeout)? {
            errln!(
                "launch: the {} (pid {}) did not exit within {:.1} s; killing it",
                self.name,
                self.pid(),
                timeout.as_secs_f64()
            );
            let _ = self.child.kill();
            self.status = Some(self.child.wait()?);
            return Ok(true);
        }
        Ok(false)
    }

    /// Waits up to `timeout` for it to exit; whether it did.
    pub(super) fn wait_for(&mut self, timeout: Duration) -> Result<bool> {
        let start = Instant::now();
        while !self.exited()? {
            if start.elapsed() >= timeout {
                return Ok(false);
            }
            std::thread::sleep(POLL);
        }
        Ok(true)
    }

    /// Waits (at most `timeout`) for the output forwarders to see the end of the child's
    /// pipes. A grandchild that inherited them (e.g. a viewer started by hand from a
    /// controller replaced by the user's own) can keep them open forever: then the
    /// remaining forwarders are left behind; they end with the launcher.
    pub(super) fn join_output(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while self.forwarders.iter().any(|f| !f.is_finished()) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        for f in self.forwarders.drain(..) {
            if f.is_finished() {
                let _ = f.join();
            } else {
                errln!(
                    "launch: the {}'s output is still open (held by a process it started); not waiting for it",
                    self.name
                );
            }
        }
    }

    pub(super) fn success(&self) -> bool {
        self.status.is_some_and(|s| s.success())
    }

    /// Exited with status `code`.
    pub(super) fn exited_with(&self, code: i32) -> bool {
        self.status.is_some_and(|s| s.code() == Some(code))
    }

    pub(super) fn describe(&self) -> String {
        match self.status {
            Some(s) => match s.code() {
                Some(c) => format!("exit {c}"),
                None => format!("{s}"),
            },
            None => "still running".to_string(),
        }
    }
}

impl Drop for ChildProc {
    fn drop(&mut self) {
        if self.status.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Copies `input` to our stdout or stderr line by line with a prefix.
fn forward(input: impl Read + Send + 'static, prefix: String, to_stderr: bool) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut reader = BufReader::new(input);
        let mut line = Vec::new();
        loop {
            line.clear();
            match reader.read_until(b'\n', &mut line) {
                Ok(0) | Err(_) => break,
                Ok(_) => {
                    let text = String::from_utf8_lossy(&line);
                    let text = text.trim_end_matches(['\n', '\r']);
                    // One write a line (stderr is unbuffered: `writeln!` wrote each piece).
                    let out = format!("{prefix}{text}\n");
                    let result = if to_stderr {
                        std::io::stderr().lock().write_all(out.as_bytes())
                    } else {
                        std::io::stdout().lock().write_all(out.as_bytes())
                    };
                    if result.is_err() {
                        // Our output is gone (closed pipe): keep draining the child.
                        continue;
                    }
                }
            }
        }
    })
}
