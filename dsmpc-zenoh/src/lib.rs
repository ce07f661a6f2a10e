//! DSMPC agents in separate processes, exchanging over Eclipse Zenoh: the
//! transport (`transport`: [`dsmpc::Exchange`] over a Zenoh session), its
//! versioned binary messages (`wire`), who may speak for which agent
//! (`owners`), its bounded log (`exchange_log`), an agent process (`agent`), the
//! records each process writes and their merge (`records`), and the
//! launcher that starts processes on loopback (`launch`), and a run's
//! certificates for mutual TLS (`certs`, feature `tls`). The program is
//! `dsmpc-agent`; `dsmpc agent` and `dsmpc run --processes N` call it.

pub mod agent;
#[cfg(feature = "tls")]
pub mod certs;
pub mod exchange_log;
pub mod launch;
pub mod owners;
pub mod records;
pub mod transport;
pub mod wire;

/// The files of a host's directory of certificates (`--tls DIR`, written by
/// `dsmpc-agent certs`): the run's CA, the host's certificate and its key.
pub const CA: &str = "ca.pem";
pub const CERTIFICATE: &str = "cert.pem";
pub const KEY: &str = "key.pem";
