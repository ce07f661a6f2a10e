//! A run's certificates for mutual TLS (`dsmpc-agent certs`): a CA made
//! for the run and, per host, a certificate it signs whose common name is
//! the host's user in the owners file. The CA's key stays where the
//! command ran (it signs nothing more once the hosts have theirs); each
//! host gets its own directory: the CA's certificate, its certificate and
//! its key, and nothing of the others'.

use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair, KeyUsagePurpose,
    SanType,
};
use std::path::Path;

use crate::{CA, CERTIFICATE, KEY};

/// Writes into `out`: `ca.pem` and `ca-key.pem` (the CA; keep the key off
/// the hosts), and for each name a directory `out/<name>/` with `ca.pem`,
/// `cert.pem` and `key.pem` (common name `<name>`; also valid for
/// `localhost` and 127.0.0.1, for runs on one machine).
pub fn write_certificates(out: &Path, names: &[String]) -> Result<(), String> {
    check_names(names)?;
    let error = |e: rcgen::Error| format!("certificates: {e}");
    let ca_key = KeyPair::generate().map_err(error)?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(error)?;
    ca.distinguished_name.push(DnType::CommonName, "dsmpc run CA");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let ca_pem = ca.self_signed(&ca_key).map_err(error)?.pem();
    write(&out.join(CA), &ca_pem, false)?;
    write(&out.join("ca-key.pem"), &ca_key.serialize_pem(), true)?;
    let issuer = Issuer::new(ca, ca_key);
    for name in names {
        let key = KeyPair::generate().map_err(error)?;
        let mut host = CertificateParams::new(vec![name.clone(), "localhost".to_string()]).map_err(error)?;
        host.subject_alt_names
            .push(SanType::IpAddress(std::net::Ipv4Addr::LOCALHOST.into()));
        host.distinguished_name.push(DnType::CommonName, name.as_str());
        host.extended_key_usages = vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth];
        let certificate = host.signed_by(&key, &issuer).map_err(error)?;
        let dir = out.join(name);
        write(&dir.join(CA), &ca_pem, false)?;
        write(&dir.join(CERTIFICATE), &certificate.pem(), false)?;
        write(&dir.join(KEY), &key.serialize_pem(), true)?;
    }
    Ok(())
}

/// Names become common names and directories: letters, digits, `.`, `-`
/// and `_`, not empty, none twice.
fn check_names(names: &[String]) -> Result<(), String> {
    if names.is_empty() {
        return Err("--names: at least one host".into());
    }
    for (k, name) in names.iter().enumerate() {
        let plain = |c: char| c.is_ascii_alphanumeric() || "._-".contains(c);
        if name.is_empty() || !name.chars().all(plain) || name.starts_with('.') {
            return Err(format!(
                "--names: `{name}`: a host's name is letters, digits, `.`, `-` and `_` (not starting with `.`)"
            ));
        }
        if names[..k].contains(name) {
            return Err(format!("--names: `{name}` named twice"));
        }
    }
    Ok(())
}

/// Writes `text` to `path` (its directory made), readable by its owner
/// only if `secret`.
fn write(path: &Path, text: &str, secret: bool) -> Result<(), String> {
    let at = |e: std::io::Error| format!("{}: {e}", path.display());
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(at)?;
    }
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    if secret {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let mut file = options.open(path).map_err(at)?;
    // `mode` applies to a new file only: one written over keeps its own
    // permissions unless they are set here, before the key is written.
    #[cfg(unix)]
    if secret {
        use std::os::unix::fs::PermissionsExt;
        file.set_permissions(std::fs::Permissions::from_mode(0o600))
            .map_err(at)?;
    }
    std::io::Write::write_all(&mut file, text.as_bytes()).map_err(at)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_host_gets_the_ca_its_certificate_and_its_key_only() {
        let out = std::env::temp_dir().join(format!("dsmpc-certs-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        write_certificates(&out, &["alpha".into(), "beta".into()]).unwrap();
        for name in ["alpha", "beta"] {
            let mut files: Vec<String> = (std::fs::read_dir(out.join(name)).unwrap())
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            files.sort();
            assert_eq!(files, [CA, CERTIFICATE, KEY]);
            let key = std::fs::read_to_string(out.join(name).join(KEY)).unwrap();
            assert!(key.starts_with("-----BEGIN PRIVATE KEY-----"));
        }
        assert!(out.join("ca-key.pem").exists());
        assert_eq!(
            std::fs::read(out.join(CA)).unwrap(),
            std::fs::read(out.join("beta").join(CA)).unwrap()
        );
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(out.join("alpha").join(KEY))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600);
            // Written over a key readable by everyone, the key is the owner's only.
            let key = out.join("alpha").join(KEY);
            std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o644)).unwrap();
            write_certificates(&out, &["alpha".into()]).unwrap();
            assert_eq!(std::fs::metadata(&key).unwrap().permissions().mode() & 0o777, 0o600);
        }
        let _ = std::fs::remove_dir_all(&out);
        assert!(write_certificates(&out, &["a/b".into()])
            .unwrap_err()
            .contains("letters, digits"));
        assert!(write_certificates(&out, &["a".into(), "a".into()])
            .unwrap_err()
            .contains("twice"));
    }
}
