//! The link's TLS material: checked before anything starts, and made for a lab by
//! `imp-link make-certs` (docs/cross-host.md, "Security").
//!
//! zenoh's `transport_tls` does the encryption and the mutual authentication; this module only
//! makes sure the three files it will load are there, private, current and of one CA, so a
//! mistake is a clear start-up error naming the file instead of a handshake that fails later
//! on the other host. The certificate is verified as rustls verifies it in the handshake
//! (`rustls-webpki`, both for server and for client authentication).

use std::fs::{DirBuilder, OpenOptions};
use std::io::Write;
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::time::Duration;

use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};
use rustls_pki_types::pem::PemObject;
use rustls_pki_types::{CertificateDer, PrivateKeyDer, UnixTime};
use time::OffsetDateTime;

use crate::LinkError;

/// One host's files, as `make-certs` writes them into that host's directory.
pub const CA_FILE: &str = "ca.pem";
pub const CERT_FILE: &str = "cert.pem";
pub const KEY_FILE: &str = "key.pem";
/// The CA's own key, written beside the hosts' directories; it stays with whoever makes the
/// material and is needed again only to issue new host certificates.
pub const CA_KEY_FILE: &str = "ca.key";

/// What a host needs for mutual TLS: the lab's CA certificate (whom to trust), its own
/// certificate (signed by that CA) and its private key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    pub ca: PathBuf,
    pub cert: PathBuf,
    pub key: PathBuf,
}

/// A host's certificate as the start-up check found it.
#[derive(Debug, Clone)]
pub struct CheckedCertificate {
    /// End of its validity [s since the Unix epoch].
    pub not_after_s: u64,
}

impl TlsFiles {
    /// `ca.pem`, `cert.pem` and `key.pem` in `dir`, as `make-certs` writes them for one host.
    pub fn in_dir(dir: &Path) -> TlsFiles {
        TlsFiles {
            ca: dir.join(CA_FILE),
            cert: dir.join(CERT_FILE),
            key: dir.join(KEY_FILE),
        }
    }

    /// Every check the handshake would otherwise fail on later: each file readable; the key
    /// file private to its owner; the CA file a CA certificate; the certificate current, signed
    /// by that CA and fit for both TLS roles; the key the certificate's. Errors name the file.
    pub fn check(&self) -> Result<CheckedCertificate, LinkError> {
        let ca_pem = read(&self.ca)?;
        let cert_pem = read(&self.cert)?;
        check_private(&self.key)?;
        let key_pem = read(&self.key)?;
        let bad =
            |path: &Path, what: String| LinkError::BadInput(format!("{}: {what}", path.display()));

        let ca_der = pem_certificates(&ca_pem, &self.ca)?;
        let anchors = ca_der
            .iter()
            .map(|der| {
                webpki::anchor_from_trusted_cert(der)
                    .map_err(|e| bad(&self.ca, format!("not a CA certificate ({e})")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let chain = pem_certificates(&cert_pem, &self.cert)?;
        let end_entity = webpki::EndEntityCert::try_from(&chain[0])
            .map_err(|e| bad(&self.cert, format!("not a certificate ({e})")))?;
        let now = UnixTime::now();
        for usage in [
            webpki::KeyUsage::server_auth(),
            webpki::KeyUsage::client_auth(),
        ] {
            end_entity
                .verify_for_usage(
                    webpki::ALL_VERIFICATION_ALGS,
                    &anchors,
                    &chain[1..],
                    now,
                    usage,
                    None,
                    None,
                )
                .map_err(|e| bad(&self.cert, refusal(&e, &self.ca)))?;
        }
        let key = PrivateKeyDer::from_pem_slice(&key_pem)
            .map_err(|e| bad(&self.key, format!("no private key in it ({e})")))?;
        let signing_key = rustls::crypto::ring::sign::any_supported_type(&key)
            .map_err(|e| bad(&self.key, format!("not a usable private key ({e})")))?;
        rustls::sign::CertifiedKey::new(chain.clone(), signing_key)
            .keys_match()
            .map_err(|e| {
                bad(
                    &self.key,
                    format!("not the key of {} ({e})", self.cert.display()),
                )
            })?;
        let not_after_s = x509_not_after(&chain[0]).unwrap_or(0);
        Ok(CheckedCertificate { not_after_s })
    }
}

fn read(path: &Path) -> Result<Vec<u8>, LinkError> {
    std::fs::read(path)
        .map_err(|e| LinkError::BadInput(format!("{}: cannot read it: {e}", path.display())))
}

/// A key file anyone but its owner can read, write or search is refused: the key is what
/// admits a host to the lab.
fn check_private(path: &Path) -> Result<(), LinkError> {
    let mode = std::fs::metadata(path)
        .map_err(|e| LinkError::BadInput(format!("{}: cannot read it: {e}", path.display())))?
        .permissions()
        .mode();
    if mode & 0o077 != 0 {
        return Err(LinkError::BadInput(format!(
            "{}: private key readable by others (mode {:03o}); make it the owner's alone: chmod 600 {}",
            path.display(),
            mode & 0o777,
            path.display()
        )));
    }
    Ok(())
}

fn pem_certificates(pem: &[u8], path: &Path) -> Result<Vec<CertificateDer<'static>>, LinkError> {
    let certificates = CertificateDer::pem_slice_iter(pem)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| {
            LinkError::BadInput(format!("{}: not PEM certificates ({e})", path.display()))
        })?;
    if certificates.is_empty() {
        return Err(LinkError::BadInput(format!(
            "{}: no PEM certificate in it",
            path.display()
        )));
    }
    Ok(certificates)
}

/// Why the certificate was refused, in words.
fn refusal(error: &webpki::Error, ca: &Path) -> String {
    match error {
        webpki::Error::CertExpired { not_after, .. } => {
            format!("certificate expired on {}", utc(not_after.as_secs()))
        }
        webpki::Error::CertNotValidYet { not_before, .. } => {
            format!("certificate not valid before {}", utc(not_before.as_secs()))
        }
        webpki::Error::UnknownIssuer | webpki::Error::InvalidSignatureForPublicKey => {
            format!("certificate not signed by the CA in {}", ca.display())
        }
        other => format!(
            "certificate refused against the CA in {} ({other:?})",
            ca.display()
        ),
    }
}

fn utc(seconds: u64) -> String {
    OffsetDateTime::from_unix_timestamp(seconds as i64).map_or_else(
        |_| format!("{seconds} s after the epoch"),
        |t| format!("{} {:02}:{:02} UTC", t.date(), t.hour(), t.minute()),
    )
}

/// A certificate's notAfter, for the start-up line.
fn x509_not_after(der: &CertificateDer) -> Option<u64> {
    let (_, certificate) = x509_parser::parse_x509_certificate(der).ok()?;
    u64::try_from(certificate.validity().not_after.timestamp()).ok()
}

impl CheckedCertificate {
    /// `valid until …` for the start-up line.
    pub fn valid_until(&self) -> String {
        utc(self.not_after_s)
    }
}

/// One host of a lab: its name (the directory and the certificate's common name) and the names
/// and addresses the other host reaches it by (the certificate's subject alternative names,
/// checked by the connecting side).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabHost {
    pub name: String,
    pub addresses: Vec<String>,
}

impl std::str::FromStr for LabHost {
    type Err = String;

    /// `NAME=ADDR[,ADDR…]`, e.g. `host-a=192.0.2.10,host-a.lab`.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (name, addresses) = text
            .split_once('=')
            .ok_or_else(|| format!("{text:?}: expected NAME=ADDR[,ADDR...]"))?;
        let addresses: Vec<String> = addresses
            .split(',')
            .map(str::trim)
            .filter(|a| !a.is_empty())
            .map(String::from)
            .collect();
        let plain = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.';
        if name.is_empty() || !name.chars().all(plain) {
            return Err(format!(
                "{name:?}: a host name is letters, digits, '-', '_' and '.'"
            ));
        }
        if addresses.is_empty() {
            return Err(format!("{text:?}: no address after '='"));
        }
        Ok(LabHost {
            name: name.to_string(),
            addresses,
        })
    }
}

/// What `make-certs` writes, and how long it lasts.
#[derive(Debug, Clone)]
pub struct LabMaterial {
    pub out: PathBuf,
    pub hosts: Vec<LabHost>,
    /// Validity of each host certificate.
    pub host_validity: Duration,
    /// Validity of a new CA.
    pub ca_validity: Duration,
    /// Issue with this existing CA (its `ca.pem` and `ca.key`) instead of making a new one.
    pub existing_ca: Option<PathBuf>,
}

impl LabMaterial {
    /// Writes `OUT/ca.pem` and `OUT/ca.key` (a new CA, unless an existing one issues), and per
    /// host `OUT/NAME/{ca.pem,cert.pem,key.pem}`; keys 0600, directories 0700. Refuses to
    /// replace a file. Returns the files written.
    pub fn write(&self) -> Result<Vec<PathBuf>, LinkError> {
        let bad = |e: rcgen::Error| LinkError::BadInput(format!("certificate: {e}"));
        let now = OffsetDateTime::now_utc();
        let mut written = Vec::new();
        private_dir(&self.out)?;
        let (issuer, ca_pem) = match &self.existing_ca {
            Some(dir) => {
                let ca_pem = String::from_utf8_lossy(&read(&dir.join(CA_FILE))?).into_owned();
                let key_path = dir.join(CA_KEY_FILE);
                check_private(&key_path)?;
                let key_pem = String::from_utf8_lossy(&read(&key_path)?).into_owned();
                let key = KeyPair::from_pem(&key_pem).map_err(|e| {
                    LinkError::BadInput(format!("{}: no CA key in it ({e})", key_path.display()))
                })?;
                let issuer = Issuer::from_ca_cert_pem(&ca_pem, key).map_err(|e| {
                    LinkError::BadInput(format!(
                        "{}: no CA certificate in it ({e})",
                        dir.join(CA_FILE).display()
                    ))
                })?;
                (issuer, ca_pem)
            }
            None => {
                let key = KeyPair::generate().map_err(bad)?;
                let mut params = CertificateParams::new(Vec::<String>::new()).map_err(bad)?;
                params
                    .distinguished_name
                    .push(DnType::CommonName, "imp-cosim link CA");
                params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
                params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
                params.not_before = now - time::Duration::minutes(5);
                params.not_after = now + self.ca_validity;
                let certificate = params.self_signed(&key).map_err(bad)?;
                written.push(create(&self.out.join(CA_FILE), &certificate.pem(), 0o644)?);
                written.push(create(
                    &self.out.join(CA_KEY_FILE),
                    &key.serialize_pem(),
                    0o600,
                )?);
                (Issuer::new(params, key), certificate.pem())
            }
        };
        for host in &self.hosts {
            let dir = self.out.join(&host.name);
            private_dir(&dir)?;
            let key = KeyPair::generate().map_err(bad)?;
            let mut params = CertificateParams::new(host.addresses.clone())
                .map_err(|e| LinkError::BadInput(format!("host {}: {e}", host.name)))?;
            params
                .distinguished_name
                .push(DnType::CommonName, &host.name);
            params.extended_key_usages = vec![
                ExtendedKeyUsagePurpose::ServerAuth,
                ExtendedKeyUsagePurpose::ClientAuth,
            ];
            params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
            params.not_before = now - time::Duration::minutes(5);
            params.not_after = now + self.host_validity;
            let certificate = params.signed_by(&key, &issuer).map_err(bad)?;
            written.push(create(&dir.join(CA_FILE), &ca_pem, 0o644)?);
            written.push(create(&dir.join(CERT_FILE), &certificate.pem(), 0o644)?);
            written.push(create(&dir.join(KEY_FILE), &key.serialize_pem(), 0o600)?);
        }
        Ok(written)
    }
}

/// Creates `dir` (0700) if it does not exist.
fn private_dir(dir: &Path) -> Result<(), LinkError> {
    DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .map_err(|e| LinkError::BadInput(format!("{}: cannot create it: {e}", dir.display())))
}

/// Writes a new file with `mode` from the start (a key is never readable by others, not even
/// for a moment); an existing file is never replaced.
fn create(path: &Path, text: &str, mode: u32) -> Result<PathBuf, LinkError> {
    let failed = |e: std::io::Error| LinkError::BadInput(format!("{}: {e}", path.display()));
    let mut file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(path)
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::AlreadyExists => LinkError::BadInput(format!(
                "{}: exists already; make-certs never replaces material (write into a new directory)",
                path.display()
            )),
            _ => failed(e),
        })?;
    file.write_all(text.as_bytes()).map_err(failed)?;
    Ok(path.to_path_buf())
}
