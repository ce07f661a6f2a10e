//! DSMPC agents in separate processes, exchanging over Eclipse Zenoh: the
//! transport (`transport`: [`dsmpc::Exchange`] over a Zenoh session), its
//! versioned binary messages (`wire`), who may speak for which agent
//! (`owners`), its bounded log (`exchange_log`), an agent process (`agent`), the
//! records each process writes and their merge (`records`), and the
//! launcher that starts processes on loopback (`launch`). The program is
//! `dsmpc-agent`; `dsmpc agent` and `dsmpc run --processes N` call it.

pub mod agent;
pub mod exchange_log;
pub mod launch;
pub mod owners;
pub mod records;
pub mod transport;
pub mod wire;
