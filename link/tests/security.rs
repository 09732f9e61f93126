//! The link's security on loopback: the material `make-certs` writes, every start-up refusal of
//! bad material (exit 2, naming the file, before anything starts), mutual TLS that carries the
//! link and refuses a host without the lab's certificate, and a link end that takes messages
//! only from the session it is bound to.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use imp_link::session::{LinkSession, Side};
use imp_link::tls::{LabHost, LabMaterial, TlsFiles, CA_FILE, CA_KEY_FILE, CERT_FILE, KEY_FILE};
use imp_link::wire::LinkMessage;
use imp_link::{LinkError, LinkSettings, Security, DEFAULT_SILENCE_LIMIT};
use zenoh::Wait;

const YEAR: Duration = Duration::from_secs(365 * 86_400);

/// A lab of `host-a` and `host-b`, both reached at 127.0.0.1.
fn lab(out: &Path) -> Vec<PathBuf> {
    LabMaterial {
        out: out.to_path_buf(),
        hosts: ["host-a=127.0.0.1", "host-b=127.0.0.1,localhost"]
            .iter()
            .map(|h| h.parse::<LabHost>().unwrap())
            .collect(),
        host_validity: YEAR,
        ca_validity: YEAR,
        existing_ca: None,
    }
    .write()
    .unwrap()
}

fn mode(path: &Path) -> u32 {
    std::fs::metadata(path).unwrap().permissions().mode() & 0o777
}

#[test]
fn make_certs_writes_private_keys_and_material_that_passes_the_checks() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lab");
    let written = lab(&out);
    assert_eq!(written.len(), 2 + 2 * 3, "{written:?}");
    assert_eq!(mode(&out.join(CA_KEY_FILE)), 0o600);
    for host in ["host-a", "host-b"] {
        assert_eq!(mode(&out.join(host)), 0o700, "{host}");
        assert_eq!(mode(&out.join(host).join(KEY_FILE)), 0o600, "{host}");
        TlsFiles::in_dir(&out.join(host))
            .check()
            .unwrap_or_else(|e| panic!("{host}: {e}"));
    }
    // Never replaces material.
    let again = LabMaterial {
        out: out.clone(),
        hosts: vec!["host-a=127.0.0.1".parse().unwrap()],
        host_validity: YEAR,
        ca_validity: YEAR,
        existing_ca: None,
    }
    .write();
    assert!(
        matches!(&again, Err(LinkError::BadInput(m)) if m.contains("exists already")),
        "{again:?}"
    );
    // A new host certificate from the same CA (rotation) passes against the old ca.pem.
    let rotated = dir.path().join("rotated");
    LabMaterial {
        out: rotated.clone(),
        hosts: vec!["host-a=127.0.0.1".parse().unwrap()],
        host_validity: YEAR,
        ca_validity: YEAR,
        existing_ca: Some(out.clone()),
    }
    .write()
    .unwrap();
    TlsFiles {
        ca: out.join("host-b").join(CA_FILE),
        ..TlsFiles::in_dir(&rotated.join("host-a"))
    }
    .check()
    .unwrap();
}

/// `imp-link far` with `host-a`'s directory after `spoil` changed it: exit code and stderr.
fn far_with(spoil: impl FnOnce(&Path, &Path)) -> (Option<i32>, String) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lab");
    lab(&out);
    let host = out.join("host-a");
    spoil(&host, dir.path());
    let output = Command::new(env!("CARGO_BIN_EXE_imp-link"))
        .args(["far", "--role", "controller", "--run-id", "bad-tls"])
        .args(["--connect", "tls/127.0.0.1:9", "--tls"])
        .arg(&host)
        .args(["--attach-timeout-s", "5"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    (output.status.code(), stderr)
}

/// Another lab's `host-a` material.
fn foreign(dir: &Path) -> PathBuf {
    let other = dir.join("other-lab");
    lab(&other);
    other.join("host-a")
}

#[test]
fn each_bad_material_fails_at_start_with_exit_2_naming_the_file() {
    type Spoil = Box<dyn FnOnce(&Path, &Path)>;
    let cases: Vec<(&str, &str, &str, Spoil)> = vec![
        (
            "missing CA",
            CA_FILE,
            "cannot read it",
            Box::new(|host, _| std::fs::remove_file(host.join(CA_FILE)).unwrap()),
        ),
        (
            // Root reads any file whatever its mode: a directory in its place cannot be read.
            "unreadable certificate",
            CERT_FILE,
            "cannot read it",
            Box::new(|host, _| {
                std::fs::remove_file(host.join(CERT_FILE)).unwrap();
                std::fs::create_dir(host.join(CERT_FILE)).unwrap();
            }),
        ),
        (
            "missing key",
            KEY_FILE,
            "cannot read it",
            Box::new(|host, _| std::fs::remove_file(host.join(KEY_FILE)).unwrap()),
        ),
        (
            "key readable by others",
            KEY_FILE,
            "private key readable by others (mode 644)",
            Box::new(|host, _| {
                let key = host.join(KEY_FILE);
                std::fs::set_permissions(key, std::fs::Permissions::from_mode(0o644)).unwrap()
            }),
        ),
        (
            "certificate of another CA",
            CERT_FILE,
            "certificate not signed by the CA in",
            Box::new(|host, dir| {
                let other = foreign(dir);
                for file in [CERT_FILE, KEY_FILE] {
                    std::fs::remove_file(host.join(file)).unwrap();
                    std::fs::copy(other.join(file), host.join(file)).unwrap();
                }
            }),
        ),
        (
            "expired certificate",
            CERT_FILE,
            "certificate expired on",
            Box::new(|host, _| expire(host)),
        ),
        (
            "key of another certificate",
            KEY_FILE,
            "not the key of",
            Box::new(|host, _| {
                let other = host.parent().unwrap().join("host-b").join(KEY_FILE);
                std::fs::remove_file(host.join(KEY_FILE)).unwrap();
                std::fs::copy(other, host.join(KEY_FILE)).unwrap();
            }),
        ),
    ];
    for (case, file, why, spoil) in cases {
        let mut named = PathBuf::new();
        let (code, stderr) = far_with(|host, dir| {
            named = host.join(file);
            spoil(host, dir)
        });
        assert_eq!(code, Some(2), "{case}: {stderr}");
        assert!(
            stderr.contains(&named.display().to_string()) && stderr.contains(why),
            "{case}: expected {} and {why:?} in: {stderr}",
            named.display()
        );
        // Refused before the far side created the run's services or opened the link.
        assert!(!stderr.contains("waiting up to"), "{case}: {stderr}");
    }
}

/// Replaces host's certificate by one of the same CA and key that expired yesterday.
fn expire(host: &Path) {
    let lab = host.parent().unwrap();
    let read = |path: PathBuf| std::fs::read_to_string(path).unwrap();
    let ca_key = rcgen::KeyPair::from_pem(&read(lab.join(CA_KEY_FILE))).unwrap();
    let issuer = rcgen::Issuer::from_ca_cert_pem(&read(lab.join(CA_FILE)), ca_key).unwrap();
    let key = rcgen::KeyPair::from_pem(&read(host.join(KEY_FILE))).unwrap();
    let mut params = rcgen::CertificateParams::new(vec!["127.0.0.1".to_string()]).unwrap();
    let now = time::OffsetDateTime::now_utc();
    params.not_before = now - time::Duration::days(30);
    params.not_after = now - time::Duration::days(1);
    let certificate = params.signed_by(&key, &issuer).unwrap();
    std::fs::write(host.join(CERT_FILE), certificate.pem()).unwrap();
}

#[test]
fn a_tcp_endpoint_beside_tls_is_refused_at_start() {
    let dir = tempfile::tempdir().unwrap();
    lab(&dir.path().join("lab"));
    let output = Command::new(env!("CARGO_BIN_EXE_imp-link"))
        .args(["near", "--role", "controller", "--run-id", "bad-endpoint"])
        .args(["--listen", "tcp/127.0.0.1:9", "--tls"])
        .arg(dir.path().join("lab").join("host-a"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("endpoint tcp/127.0.0.1:9"), "{stderr}");
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn settings(listen: &[String], connect: &[String], tls: Option<&Path>) -> LinkSettings {
    LinkSettings {
        zenoh_config: None,
        listen: listen.to_vec(),
        connect: connect.to_vec(),
        name: "security-test".into(),
        silence_limit: DEFAULT_SILENCE_LIMIT,
        connect_timeout: Duration::from_secs(3),
        tls_dir: tls.map(Path::to_path_buf),
        insecure: tls.is_none(),
    }
}

fn open(side: Side, settings: &LinkSettings, run: Option<&str>) -> Result<LinkSession, LinkError> {
    let prepared = settings.prepare()?;
    LinkSession::open(side, settings, prepared.config, run)
}

/// Polls `links` (keeping them alive) until `done` returns a value, for at most 10 s.
fn poll<T>(
    links: &mut [&mut LinkSession],
    mut done: impl FnMut(&mut [&mut LinkSession]) -> Option<T>,
) -> T {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if let Some(value) = done(links) {
            return value;
        }
        for link in links.iter_mut() {
            link.keep_alive().unwrap();
        }
        assert!(Instant::now() < deadline, "nothing happened within 10 s");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The next message other than an alive one.
fn next(link: &mut LinkSession) -> Option<LinkMessage> {
    match link.try_receive().unwrap() {
        Some(LinkMessage::Alive { .. }) | None => None,
        Some(message) => Some(message),
    }
}

#[test]
fn mutual_tls_carries_the_link_and_refuses_a_host_of_another_ca() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lab");
    lab(&out);
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let a = settings(
        std::slice::from_ref(&endpoint),
        &[],
        Some(&out.join("host-a")),
    );
    let prepared = a.prepare().unwrap();
    assert!(matches!(prepared.security, Security::MutualTls { .. }));
    let mut near = LinkSession::open(Side::Near, &a, prepared.config, Some("run-1")).unwrap();
    let b = settings(
        &[],
        std::slice::from_ref(&endpoint),
        Some(&out.join("host-b")),
    );
    let mut far = open(Side::Far, &b, None).unwrap();
    far.send(&LinkMessage::Ready).unwrap();
    poll(&mut [&mut near, &mut far], |links| {
        links[1].send(&LinkMessage::Ready).unwrap();
        next(links[0]).filter(|m| matches!(m, LinkMessage::Ready))
    });

    // A host with a valid certificate of another lab: the TLS handshake fails, and with
    // `exit_on_failure` opening the session gives up after the connect timeout.
    let other = dir.path().join("other");
    lab(&other);
    let intruder = settings(
        &[],
        std::slice::from_ref(&endpoint),
        Some(&other.join("host-b")),
    );
    // It tries for the connect timeout, while the link keeps itself alive.
    let trying = std::thread::spawn(move || open(Side::Far, &intruder, None).map(|_| ()));
    poll(&mut [&mut near, &mut far], |links| {
        for link in links.iter_mut() {
            while link.try_receive().unwrap().is_some() {}
        }
        trying.is_finished().then_some(())
    });
    let refused = trying.join().unwrap();
    assert!(matches!(refused, Err(LinkError::Zenoh(_))), "{refused:?}");
    // The link goes on.
    poll(&mut [&mut near, &mut far], |links| {
        links[0]
            .send(&LinkMessage::Finished("still here".into()))
            .unwrap();
        next(links[1]).filter(|m| matches!(m, LinkMessage::Finished(_)))
    });
}

#[test]
fn a_second_far_side_is_refused_and_a_stray_publisher_never_heard() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let a = settings(std::slice::from_ref(&endpoint), &[], None);
    let b = settings(&[], std::slice::from_ref(&endpoint), None);
    let mut near = open(Side::Near, &a, Some("run-2")).unwrap();
    let mut far = open(Side::Far, &b, None).unwrap();
    poll(&mut [&mut near, &mut far], |links| {
        links[1].send(&LinkMessage::Ready).unwrap();
        next(links[0]).filter(|m| matches!(m, LinkMessage::Ready))
    });

    // A second far side binds to the near side, which refuses it.
    let mut second = open(Side::Far, &b, None).unwrap();
    let refusal = poll(&mut [&mut near, &mut far], |_| match second.try_receive() {
        Err(e) => Some(e),
        Ok(_) => {
            let _ = second.send(&LinkMessage::Finished("from the second far side".into()));
            None
        }
    });
    assert!(
        matches!(&refusal, LinkError::Refused { why, .. } if why.contains("one far side per run")),
        "{refusal}"
    );

    // A raw zenoh session publishing on the near side's keys, as if it were a far side.
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"peer\"").unwrap();
    config
        .insert_json5("connect/endpoints", &format!("[{endpoint:?}]"))
        .unwrap();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let stray = zenoh::open(config).wait().unwrap();
    let key = format!(
        "imp/link/security-test/run-2/{}/{}",
        stray.zid(),
        near.zid()
    );
    let stray_message = LinkMessage::Finished("stray".into()).encode();
    // Only the bound far side's messages arrive, however many the others put.
    let mut heard = Vec::new();
    for round in 0..200 {
        stray.put(&key, stray_message.clone()).wait().unwrap();
        let _ = second.send(&LinkMessage::Finished("second".into()));
        if round % 20 == 0 {
            far.send(&LinkMessage::Finished(format!("far {round}")))
                .unwrap();
        }
        while let Some(message) = next(&mut near) {
            // The far side's Ready of the first exchange may still be queued.
            if !matches!(message, LinkMessage::Ready) {
                heard.push(message);
            }
        }
        near.keep_alive().unwrap();
        far.keep_alive().unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(!heard.is_empty(), "the bound far side was not heard");
    for message in &heard {
        assert!(
            matches!(message, LinkMessage::Finished(how) if how.starts_with("far ")),
            "{message:?} reached the near side"
        );
    }
}
