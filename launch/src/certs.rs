//! `ikt certs DIR --robots N`: a development CA and one certificate per
//! participant of a secured run (file names and common names from
//! `ikt_net::tls`). For trials and labs; a fleet would use its own PKI with
//! the same common names.

use ikt_net::tls::{Identity, TlsDir};
use ikt_wire::RobotId;
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair, KeyUsagePurpose,
};
use std::path::PathBuf;

/// Arguments of `ikt certs`.
#[derive(clap::Args, Debug, Clone)]
pub struct CertsArgs {
    /// Folder to write (created; existing files are overwritten)
    pub dir: PathBuf,
    /// Robots 0..N get a certificate each
    #[arg(long)]
    pub robots: u16,
    /// Host names or IP addresses the hub (world or router) is reached at, besides localhost and 127.0.0.1
    #[arg(long = "host")]
    pub hosts: Vec<String>,
    /// Host hubs to write a certificate for, by the robots each serves
    /// (`--hub 0-19 --hub 20-39`): the certificate names its range, and a
    /// world holds the hub to it
    #[arg(long = "hub", value_delimiter = ',')]
    pub hubs: Vec<ikt_wire::hub::HubRange>,
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn write_private(path: &std::path::Path, text: &str) -> Result<(), String> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    f.write_all(text.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))
}

/// Write the CA and every certificate; returns how many identities were written.
pub fn write(a: &CertsArgs) -> Result<usize, String> {
    let dir = TlsDir::new(&a.dir);
    std::fs::create_dir_all(dir.path()).map_err(|e| format!("{}: {e}", a.dir.display()))?;
    let ca_key = KeyPair::generate().map_err(err)?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(err)?;
    ca.distinguished_name.push(DnType::CommonName, "ikt development CA");
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let ca_cert = ca.self_signed(&ca_key).map_err(err)?;
    std::fs::write(dir.ca(), ca_cert.pem()).map_err(|e| format!("{}: {e}", dir.ca().display()))?;
    let issuer = Issuer::new(ca, ca_key);
    let mut who = vec![Identity::World, Identity::Router, Identity::Observer];
    who.extend((0..a.robots).map(|r| Identity::Robot(RobotId(r))));
    who.extend(a.hubs.iter().map(|h| Identity::Hub(*h)));
    let mut hub_names = vec!["localhost".to_string(), "127.0.0.1".to_string()];
    hub_names.extend(a.hosts.iter().cloned());
    for w in &who {
        // Only a hub is named by host; the rest are known by common name alone.
        let names = if w.serves() { hub_names.clone() } else { vec![] };
        let mut p = CertificateParams::new(names).map_err(|e| format!("--host: {e}"))?;
        p.distinguished_name.push(DnType::CommonName, w.common_name());
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages = if w.serves() {
            vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth]
        } else {
            vec![ExtendedKeyUsagePurpose::ClientAuth]
        };
        let key = KeyPair::generate().map_err(err)?;
        let cert = p.signed_by(&key, &issuer).map_err(err)?;
        std::fs::write(dir.cert(*w), cert.pem()).map_err(|e| format!("{}: {e}", dir.cert(*w).display()))?;
        write_private(&dir.key(*w), &key.serialize_pem())?;
    }
    Ok(who.len())
}

/// `ikt certs`: exit code.
pub fn main(a: &CertsArgs) -> i32 {
    match write(a) {
        Ok(n) => {
            println!(
                "wrote ca.crt and {n} certificates (world, router, observer, robot-0..{}) to {}",
                a.robots.saturating_sub(1),
                a.dir.display()
            );
            0
        }
        Err(e) => {
            eprintln!("ikt certs: {e}");
            2
        }
    }
}
