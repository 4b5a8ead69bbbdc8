//! The plant host's bridge (`launch bridge --side plant`) against a rogue peer on its link:
//! a malformed trial request gets an error reply naming what was wrong, malformed commands
//! are dropped with a message, and the bridge runs on (it stops cleanly on SIGTERM). The
//! bridge runs in an iceoryx2 domain of its own (`TOL_IOX2_CONFIG`), with no plant: nothing
//! here needs one. This test plays the peer with the bridge's own zenoh.

#![cfg(feature = "bridge")]

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use zenoh::Wait;

#[test]
fn malformed_input_on_the_link_is_refused_and_the_bridge_runs_on() {
    let dir = std::env::temp_dir().join(format!("tol-bridge-link-{}", std::process::id()));
    let root = dir.join("iox2");
    std::fs::create_dir_all(&root).expect("temp dir");
    let iox2 = dir.join("iceoryx2.toml");
    let prefix = format!("tolbl{}_", std::process::id() % 100_000);
    std::fs::write(
        &iox2,
        format!(
            "[global]\nroot-path = \"{}/\"\nprefix = \"{prefix}\"\n",
            root.display()
        ),
    )
    .expect("iceoryx2 config");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let instance = format!("tol-bl-{}", std::process::id());
    let mut bridge = Command::new(env!("CARGO_BIN_EXE_launch"))
        .args([
            "bridge",
            "--side",
            "plant",
            "--instance",
            &instance,
            "--bridge",
        ])
        .arg(format!("listen={endpoint}"))
        .env("TOL_IOX2_CONFIG", &iox2)
        .env("XDG_RUNTIME_DIR", &dir)
        .current_dir(&dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("launch bridge starts");
    let mut config = zenoh::Config::default();
    for (key, value) in [
        ("mode", "\"peer\"".to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
        ("connect/endpoints", format!("[\"{endpoint}\"]")),
        ("connect/timeout_ms", "10000".to_string()),
        ("listen/endpoints", "[]".to_string()),
    ] {
        config.insert_json5(key, &value).expect("zenoh config");
    }
    let session = zenoh::open(config).wait().expect("the rogue peer connects");
    let keys = format!("tol/{instance}");
    let start = Instant::now();
    let reply = loop {
        let replies = session
            .get(format!("{keys}/trial"))
            .payload(vec![1u8, 2, 3])
            .timeout(Duration::from_secs(2))
            .wait()
            .expect("query sent");
        if let Ok(reply) = replies.recv() {
            break reply;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no reply from the plant host's bridge"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let err = match reply.result() {
        Ok(_) => panic!("a malformed trial request was answered as valid"),
        Err(e) => e.payload().try_to_string().expect("text").into_owned(),
    };
    println!("malformed trial request: {err}");
    assert!(
        err.contains("refused") && err.contains("truncated"),
        "{err}"
    );
    session
        .put(format!("{keys}/command"), b"STA1\x04\0\0\0abcd".to_vec())
        .wait()
        .expect("put");
    std::thread::sleep(Duration::from_millis(300));
    session.close().wait().expect("close");
    assert!(
        bridge.try_wait().expect("try_wait").is_none(),
        "the bridge ended on malformed input"
    );
    // SAFETY: kill(2) on the bridge this test started.
    unsafe {
        libc::kill(bridge.id() as libc::pid_t, libc::SIGTERM);
    }
    let status = bridge.wait().expect("wait");
    let mut stderr = String::new();
    bridge
        .stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut stderr)
        .expect("read");
    println!("bridge ({status}):\n{stderr}");
    assert_eq!(status.code(), Some(130), "{stderr}");
    for needle in [
        "dropped a malformed trial request from the link: truncated record",
        "dropped a malformed command from the link: record tag \"STA1\" where \"CMD1\"",
    ] {
        assert!(stderr.contains(needle), "`{needle}` not in:\n{stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    // The domain's shared memory (its global management segment stays after its last
    // node): the prefix is this test's only.
    common::ipc::remove_private_domain_shm(&prefix);
}
