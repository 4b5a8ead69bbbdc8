//! Opening the recording: save to a file, connect to a viewer (checked first), or spawn one
//! (in its own session, falling back to a file).

use crate::telemetry::options::{TelemetryError, TelemetryOptions};
use crate::telemetry::sink::Sink;
use common::errln;
use rerun::{ApplicationId, RecordingStream, RecordingStreamBuilder};
use std::net::{Ipv4Addr, SocketAddr, TcpStream};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Opens the recording stream of `sink` (and, for `auto`, the viewer or the fallback file).
pub(in crate::telemetry) fn open(
    sink: &Sink,
    options: &TelemetryOptions,
) -> Result<(RecordingStream, Option<PathBuf>), TelemetryError> {
    let builder = || {
        let mut builder =
            RecordingStreamBuilder::new(ApplicationId::new_or_unknown(&options.application_id))
                // The sink is chosen by config: the RERUN env var does not override it.
                .enabled(true);
        if let Some(name) = &options.recording_name {
            builder = builder.recording_name(name.clone());
        }
        builder
    };
    let save = |path: &PathBuf| {
        builder()
            .save(path.clone())
            .map(|rec| (rec, Some(path.clone())))
            .map_err(|err| TelemetryError::Save {
                path: path.clone(),
                reason: err.to_string(),
            })
    };
    let connect = |url: &str| {
        probe(url).map_err(|reason| TelemetryError::Connect {
            url: url.to_owned(),
            reason,
        })?;
        builder()
            .connect_grpc_opts(url.to_owned())
            .map(|rec| (rec, None))
            .map_err(|err| TelemetryError::Connect {
                url: url.to_owned(),
                reason: err.to_string(),
            })
    };
    let (rec, path) = match sink {
        Sink::Save(path) => save(path)?,
        Sink::Connect(url) => connect(url)?,
        Sink::Spawn => match spawn_viewer(
            options.spawn_timeout,
            &options.fallback_rrd.with_extension("viewer.log"),
        ) {
            Ok(url) => connect(&url)?,
            Err(reason) => {
                let opened = save(&options.fallback_rrd)?;
                let file = options.fallback_rrd.display();
                errln!(
                    "telemetry: no rerun viewer ({reason}); saving {file}, open it with: rerun {file}"
                );
                opened
            }
        },
        // `Telemetry::start` never gets here with `Off`; a disabled stream is harmless.
        Sink::Off => (RecordingStream::disabled(), None),
    };
    rec.set_log_time_enabled(false);
    rec.set_log_tick_enabled(false);
    Ok((rec, path))
}

/// Checks that something listens at the URL's `HOST:PORT`. Rerun 0.36.3's gRPC client
/// queues 100 messages and then blocks for as long as it cannot connect, which would
/// stall the logging thread (and its exit) forever. URLs we cannot parse are left to rerun.
fn probe(url: &str) -> Result<(), String> {
    use std::net::ToSocketAddrs as _;
    let Some((_, rest)) = url.split_once("://") else {
        return Ok(());
    };
    let host_port = rest.split('/').next().unwrap_or(rest);
    let Ok(addrs) = host_port.to_socket_addrs() else {
        return Ok(());
    };
    for addr in addrs {
        if TcpStream::connect_timeout(&addr, Duration::from_millis(500)).is_ok() {
            return Ok(());
        }
    }
    Err(format!(
        "nothing listens at {host_port} (start a viewer first: rerun --port PORT)"
    ))
}

/// The port a spawned viewer listens on (rerun's default).
const VIEWER_PORT: u16 = 9876;

/// Spawns `rerun` from PATH (or finds one already listening) and waits until it accepts
/// connections. Returns the proxy URL, or why there is no viewer.
///
/// Not `rerun::spawn`: that leaves the viewer on our stdout and stderr, and a viewer that
/// outlives the run (as it should: the user is looking at it) would then hold the
/// launcher's pipes open, so `launch` would never see the controller's output end. The
/// viewer is started the same way (`--port`, memory limits, `--expect-data-soon`,
/// `--hide-welcome-screen`) in its own session, with its output in `viewer_log`.
fn spawn_viewer(timeout: Duration, viewer_log: &std::path::Path) -> Result<String, String> {
    #[cfg(target_os = "linux")]
    if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
        return Err("no DISPLAY to open a window on".to_owned());
    }
    let addr = SocketAddr::new(Ipv4Addr::LOCALHOST.into(), VIEWER_PORT);
    let url = format!("rerun+http://{addr}/proxy");
    if TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_ok() {
        return Ok(url); // a viewer is already running: reuse it
    }
    let mut cmd = viewer_command(viewer_log)?;
    let mut child = cmd.spawn().map_err(|e| {
        format!(
            "cannot start `rerun` from PATH ({e}); install it with: pip install rerun-sdk==0.36.3"
        )
    })?;
    let deadline = Instant::now() + timeout;
    loop {
        if TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_ok() {
            return Ok(url);
        }
        // The `rerun` launcher script may exit after starting the viewer; an early
        // failure shows as a non-zero status.
        if let Ok(Some(status)) = child.try_wait()
            && !status.success()
        {
            return Err(format!(
                "the viewer exited ({status}); see {}",
                viewer_log.display()
            ));
        }
        if Instant::now() >= deadline {
            return Err(format!(
                "the spawned viewer did not listen on {addr} within {} s (see {})",
                timeout.as_secs_f64(),
                viewer_log.display()
            ));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The viewer's command line: `rerun` from PATH on [`VIEWER_PORT`] with rerun's spawn
/// options, its output in `viewer_log` (created now), in a session of its own.
fn viewer_command(viewer_log: &std::path::Path) -> Result<std::process::Command, String> {
    let log = std::fs::File::create(viewer_log)
        .map_err(|e| format!("cannot create {}: {e}", viewer_log.display()))?;
    let log_err = log
        .try_clone()
        .map_err(|e| format!("cannot share {}: {e}", viewer_log.display()))?;
    let mut cmd = std::process::Command::new("rerun");
    cmd.arg(format!("--port={VIEWER_PORT}"))
        .args([
            "--memory-limit=75%",
            "--server-memory-limit=1GiB",
            "--expect-data-soon",
            "--hide-welcome-screen",
        ])
        .stdin(std::process::Stdio::null())
        .stdout(log)
        .stderr(log_err);
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt as _;
        // SAFETY: runs in the forked child before exec and only calls setsid(2), which
        // is async-signal-safe: the viewer gets its own session and outlives the run.
        unsafe {
            cmd.pre_exec(|| {
                libc::setsid();
                Ok(())
            });
        }
    }
    Ok(cmd)
}
