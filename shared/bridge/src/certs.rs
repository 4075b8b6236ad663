//! A deployment's certificates: one CA, and for each host a certificate whose common name is
//! the host's name, signed by that CA, good for both ends of a TLS link.
//!
//! The CA's key is used once, here, and never written: a deployment that gains a host makes a
//! new set. Host keys are written readable by their owner only.
//!
//! Files in a directory ([`Deployment::write`], [`files_in`]): `ca.pem`, and per host
//! `NAME.pem` and `NAME.key`.

use std::io::Write;
use std::path::{Path, PathBuf};

use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DistinguishedName, DnType, ExtendedKeyUsagePurpose,
    IsCa, KeyPair, KeyUsagePurpose,
};

use crate::security::TlsFiles;

/// Why certificates could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum CertError {
    #[error("making the certificate of {what}: {source}")]
    Make { what: String, source: rcgen::Error },
    #[error("writing {path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("{0:?}: a host name is 1-12 letters, digits or '-'")]
    HostName(String),
    #[error("host {0} is named twice")]
    Duplicate(String),
}

/// How long the certificates are good for: a deployment, not a lifetime.
const VALID_DAYS: i64 = 365;

/// A CA certificate and one certificate and key per host, as PEM text.
pub struct Deployment {
    pub ca: String,
    pub hosts: Vec<HostCertificate>,
}

pub struct HostCertificate {
    pub host: String,
    pub certificate: String,
    pub key: String,
}

fn validity(params: &mut CertificateParams) {
    let now = time::OffsetDateTime::now_utc();
    params.not_before = now - time::Duration::minutes(5);
    params.not_after = now + time::Duration::days(VALID_DAYS);
}

impl Deployment {
    /// A fresh CA (named after `name`) and a certificate for each of `hosts`.
    pub fn make(name: &str, hosts: &[&str]) -> Result<Deployment, CertError> {
        for (i, h) in hosts.iter().enumerate() {
            if h.is_empty() || h.len() > 12 || !h.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') {
                return Err(CertError::HostName(h.to_string()));
            }
            if hosts[..i].contains(h) {
                return Err(CertError::Duplicate(h.to_string()));
            }
        }
        let err = |what: &str| {
            let what = what.to_string();
            move |source| CertError::Make { what, source }
        };
        let mut ca_params = CertificateParams::default();
        ca_params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
        ca_params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let mut dn = DistinguishedName::new();
        dn.push(DnType::CommonName, format!("reorient CA {name}"));
        ca_params.distinguished_name = dn;
        validity(&mut ca_params);
        let ca_key = KeyPair::generate().map_err(err("the CA"))?;
        let ca = CertifiedIssuer::self_signed(ca_params, ca_key).map_err(err("the CA"))?;
        let mut out = Vec::new();
        for &host in hosts {
            // The host's name as its DNS name too, for peers that check names on connecting.
            let mut params = CertificateParams::new(vec![host.to_string()]).map_err(err(host))?;
            let mut dn = DistinguishedName::new();
            dn.push(DnType::CommonName, host);
            params.distinguished_name = dn;
            params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
            params.extended_key_usages =
                vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth];
            validity(&mut params);
            let key = KeyPair::generate().map_err(err(host))?;
            let certificate = params.signed_by(&key, &ca).map_err(err(host))?;
            out.push(HostCertificate {
                host: host.into(),
                certificate: certificate.pem(),
                key: key.serialize_pem(),
            });
        }
        Ok(Deployment { ca: ca.pem(), hosts: out })
    }

    /// Writes `ca.pem` and each host's `NAME.pem` and `NAME.key` (mode 0600) into `dir`, made if
    /// missing; returns the files of each host, in `hosts` order.
    pub fn write(&self, dir: &Path) -> Result<Vec<TlsFiles>, CertError> {
        std::fs::create_dir_all(dir).map_err(|source| CertError::Write { path: dir.into(), source })?;
        write_file(&dir.join("ca.pem"), &self.ca, false)?;
        let mut files = Vec::new();
        for h in &self.hosts {
            let f = files_in(dir, &h.host);
            write_file(&f.certificate, &h.certificate, false)?;
            write_file(&f.key, &h.key, true)?;
            files.push(f);
        }
        Ok(files)
    }
}

/// Host `host`'s files in a directory that [`Deployment::write`] wrote.
pub fn files_in(dir: &Path, host: &str) -> TlsFiles {
    TlsFiles {
        ca: dir.join("ca.pem"),
        certificate: dir.join(format!("{host}.pem")),
        key: dir.join(format!("{host}.key")),
    }
}

fn write_file(path: &Path, text: &str, secret: bool) -> Result<(), CertError> {
    let fail = |source| CertError::Write { path: path.into(), source };
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    if secret {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let mut file = options.open(path).map_err(fail)?;
    file.write_all(text.as_bytes()).map_err(fail)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_host_gets_a_certificate_of_its_name_signed_by_the_ca() {
        let d = Deployment::make("test", &["arm", "gpu"]).unwrap();
        assert!(d.ca.starts_with("-----BEGIN CERTIFICATE-----"));
        assert_eq!(d.hosts.iter().map(|h| h.host.as_str()).collect::<Vec<_>>(), ["arm", "gpu"]);
        for h in &d.hosts {
            assert!(h.certificate.starts_with("-----BEGIN CERTIFICATE-----"));
            assert!(h.key.starts_with("-----BEGIN PRIVATE KEY-----"));
            let der = pem_body(&h.certificate);
            let (_, cert) = x509_parser::parse_x509_certificate(&der).unwrap();
            let cn: Vec<&str> = cert.subject().iter_common_name().map(|c| c.as_str().unwrap()).collect();
            assert_eq!(cn, [h.host.as_str()]);
            assert!(cert.issuer().to_string().contains("reorient CA test"), "{}", cert.issuer());
        }
    }

    #[test]
    fn keys_are_written_for_their_owner_only() {
        let dir = tempfile::tempdir().unwrap();
        let files = Deployment::make("t", &["arm"]).unwrap().write(dir.path()).unwrap();
        assert_eq!(files, [files_in(dir.path(), "arm")]);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&files[0].key).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "key mode {mode:o}");
        }
        assert!(!dir.path().join("ca.key").exists(), "the CA's key is never written");
    }

    #[test]
    fn bad_host_names_are_refused() {
        assert!(matches!(Deployment::make("t", &["a b"]), Err(CertError::HostName(_))));
        assert!(matches!(Deployment::make("t", &["arm", "arm"]), Err(CertError::Duplicate(_))));
    }

    fn pem_body(pem: &str) -> Vec<u8> {
        use base64::Engine;
        let body: String = pem.lines().filter(|l| !l.starts_with("-----")).collect();
        base64::engine::general_purpose::STANDARD.decode(body).unwrap()
    }
}
