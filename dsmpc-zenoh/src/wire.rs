//! The binary encoding of what agents send each other, versioned: a header
//! (magic `DSMP`, version, kind, step, sender) and the report, little
//! endian, vectors as a u32 length and their f64 values. Decoding checks
//! everything a receiver relies on and says what is wrong; it never panics.

use dsmpc::{ConicFailure, EstimateReport, Failure, Group, PlanReport, SafetyForm, SolveStatus, StageZeroFinding};

/// First bytes of every message.
pub const MAGIC: &[u8; 4] = b"DSMP";
/// The encoding's version; a message of another version is rejected.
pub const VERSION: u8 = 2;

const PLAN: u8 = 1;
const ESTIMATE: u8 = 2;

/// A decoded message.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    /// After solving at `step`.
    Plan { step: usize, report: PlanReport },
    /// At the end of `step`.
    Estimate { step: usize, report: EstimateReport },
}

impl Message {
    /// The step the message belongs to.
    pub fn step(&self) -> usize {
        match self {
            Message::Plan { step, .. } | Message::Estimate { step, .. } => *step,
        }
    }

    /// The agent that sent it.
    pub fn agent(&self) -> usize {
        match self {
            Message::Plan { report, .. } => report.agent,
            Message::Estimate { report, .. } => report.agent,
        }
    }
}

/// Why bytes are not a message.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WireError {
    #[error("not a dsmpc message (bad magic)")]
    Magic,
    #[error("encoding version {0}, this build reads {VERSION}")]
    Version(u8),
    #[error("unknown message kind {0}")]
    Kind(u8),
    #[error("truncated: {0} bytes missing")]
    Truncated(usize),
    #[error("{0} bytes after the end of the message")]
    Trailing(usize),
    #[error("unknown {what} tag {tag}")]
    Tag { what: &'static str, tag: u8 },
    #[error("{what} of agent index {agent}: {len} values where {expected} belong")]
    Dimension {
        what: &'static str,
        agent: usize,
        len: usize,
        expected: usize,
    },
}

/// Appends values to a byte buffer.
#[derive(Default)]
pub struct Writer(pub Vec<u8>);

impl Writer {
    pub fn u8(&mut self, v: u8) {
        self.0.push(v);
    }

    pub fn u32(&mut self, v: usize) {
        self.0.extend_from_slice(&(v as u32).to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len());
        v.iter().for_each(|&x| self.f64(x));
    }

    pub fn str(&mut self, s: &str) {
        self.u32(s.len());
        self.0.extend_from_slice(s.as_bytes());
    }

    pub fn status(&mut self, s: &SolveStatus) {
        match s {
            SolveStatus::Solved => self.u8(0),
            SolveStatus::InexactlyFeasible { group, by } => {
                self.u8(1);
                self.group(*group);
                self.f64(*by);
            }
            SolveStatus::NotConverged { solves, step } => {
                self.u8(2);
                self.u32(*solves);
                self.f64(*step);
            }
            SolveStatus::Infeasible { group, stage_zero } => {
                self.u8(3);
                match group {
                    None => self.u8(0),
                    Some(g) => {
                        self.u8(1);
                        self.group(*g);
                    }
                }
                self.stage_zero(*stage_zero);
            }
            SolveStatus::IterationLimit { group, by } => {
                self.u8(4);
                self.group(*group);
                self.f64(*by);
            }
            SolveStatus::Violated { group, by } => {
                self.u8(5);
                self.group(*group);
                self.f64(*by);
            }
            SolveStatus::Failed(why) => {
                self.u8(6);
                self.failure(*why);
            }
        }
    }

    fn group(&mut self, g: Group) {
        self.u8(match g {
            Group::Compatibility => 0,
            Group::Safety(SafetyForm::Dhcbf) => 1,
            Group::Safety(SafetyForm::Distance) => 2,
            Group::Guard => 3,
            Group::StateBounds => 4,
            Group::Terminal => 5,
            Group::Backup => 6,
        });
    }

    fn stage_zero(&mut self, s: StageZeroFinding) {
        match s {
            StageZeroFinding::NotTested => self.u8(0),
            StageZeroFinding::NoSafeInput { psi, hard } => {
                self.u8(1);
                self.f64(psi);
                self.f64(hard);
            }
            StageZeroFinding::GuardsAloneFeasible => self.u8(2),
            StageZeroFinding::LaterStages { psi } => {
                self.u8(3);
                self.f64(psi);
            }
        }
    }

    fn failure(&mut self, f: Failure) {
        match f {
            Failure::Conic(why) => {
                self.u8(0);
                self.u8(match why {
                    ConicFailure::UpdateRejected => 0,
                    ConicFailure::SetupRejected => 1,
                    ConicFailure::NumericalError => 2,
                    ConicFailure::InsufficientProgress => 3,
                    ConicFailure::Unexpected => 4,
                });
            }
            Failure::ConicIterationLimit => self.u8(1),
            Failure::NonFiniteData => self.u8(2),
            Failure::NoEstimate => self.u8(3),
            Failure::NotSolved => self.u8(4),
            Failure::Deadline => self.u8(5),
        }
    }
}

/// Reads values from bytes, in the order a [`Writer`] wrote them.
pub struct Reader<'a> {
    bytes: &'a [u8],
}

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], WireError> {
        if self.bytes.len() < n {
            return Err(WireError::Truncated(n - self.bytes.len()));
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }

    pub fn u8(&mut self) -> Result<u8, WireError> {
        Ok(self.take(1)?[0])
    }

    pub fn u32(&mut self) -> Result<usize, WireError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    }

    pub fn f64(&mut self) -> Result<f64, WireError> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }

    pub fn f64s(&mut self) -> Result<Vec<f64>, WireError> {
        let n = self.u32()?;
        // The length is checked against what is left before anything is allocated.
        let bytes = self.take(n.checked_mul(8).ok_or(WireError::Truncated(usize::MAX))?)?;
        Ok(bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect())
    }

    pub fn str(&mut self) -> Result<String, WireError> {
        let n = self.u32()?;
        Ok(String::from_utf8_lossy(self.take(n)?).into_owned())
    }

    pub fn status(&mut self) -> Result<SolveStatus, WireError> {
        Ok(match self.u8()? {
            0 => SolveStatus::Solved,
            1 => SolveStatus::InexactlyFeasible {
                group: self.group()?,
                by: self.f64()?,
            },
            2 => SolveStatus::NotConverged {
                solves: self.u32()?,
                step: self.f64()?,
            },
            3 => {
                let group = match self.u8()? {
                    0 => None,
                    1 => Some(self.group()?),
                    tag => {
                        return Err(WireError::Tag {
                            what: "optional group",
                            tag,
                        })
                    }
                };
                SolveStatus::Infeasible {
                    group,
                    stage_zero: self.stage_zero()?,
                }
            }
            4 => SolveStatus::IterationLimit {
                group: self.group()?,
                by: self.f64()?,
            },
            5 => SolveStatus::Violated {
                group: self.group()?,
                by: self.f64()?,
            },
            6 => SolveStatus::Failed(self.failure()?),
            tag => return Err(WireError::Tag { what: "status", tag }),
        })
    }

    fn group(&mut self) -> Result<Group, WireError> {
        Ok(match self.u8()? {
            0 => Group::Compatibility,
            1 => Group::Safety(SafetyForm::Dhcbf),
            2 => Group::Safety(SafetyForm::Distance),
            3 => Group::Guard,
            4 => Group::StateBounds,
            5 => Group::Terminal,
            6 => Group::Backup,
            tag => return Err(WireError::Tag { what: "group", tag }),
        })
    }

    fn stage_zero(&mut self) -> Result<StageZeroFinding, WireError> {
        Ok(match self.u8()? {
            0 => StageZeroFinding::NotTested,
            1 => StageZeroFinding::NoSafeInput {
                psi: self.f64()?,
                hard: self.f64()?,
            },
            2 => StageZeroFinding::GuardsAloneFeasible,
            3 => StageZeroFinding::LaterStages { psi: self.f64()? },
            tag => {
                return Err(WireError::Tag {
                    what: "stage-zero finding",
                    tag,
                })
            }
        })
    }

    fn failure(&mut self) -> Result<Failure, WireError> {
        Ok(match self.u8()? {
            0 => Failure::Conic(match self.u8()? {
                0 => ConicFailure::UpdateRejected,
                1 => ConicFailure::SetupRejected,
                2 => ConicFailure::NumericalError,
                3 => ConicFailure::InsufficientProgress,
                4 => ConicFailure::Unexpected,
                tag => {
                    return Err(WireError::Tag {
                        what: "conic failure",
                        tag,
                    })
                }
            }),
            1 => Failure::ConicIterationLimit,
            2 => Failure::NonFiniteData,
            3 => Failure::NoEstimate,
            4 => Failure::NotSolved,
            5 => Failure::Deadline,
            tag => return Err(WireError::Tag { what: "failure", tag }),
        })
    }

    /// Fails unless every byte was read.
    pub fn finish(self) -> Result<(), WireError> {
        match self.bytes.len() {
            0 => Ok(()),
            n => Err(WireError::Trailing(n)),
        }
    }
}

/// The bytes of a message.
pub fn encode(message: &Message) -> Vec<u8> {
    let mut w = Writer::default();
    w.0.extend_from_slice(MAGIC);
    w.u8(VERSION);
    match message {
        Message::Plan { step, report } => {
            w.u8(PLAN);
            w.u32(*step);
            w.u32(report.agent);
            w.f64s(&report.terminal);
            match &report.stop {
                None => w.u8(0),
                Some(s) => {
                    w.u8(1);
                    w.status(s);
                }
            }
            w.f64s(&report.candidate);
        }
        Message::Estimate { step, report } => {
            w.u8(ESTIMATE);
            w.u32(*step);
            w.u32(report.agent);
            w.f64s(&report.states);
            w.f64s(&report.inputs);
            w.f64s(&report.applied);
            w.f64s(&report.commitment);
        }
    }
    w.0
}

/// The message in `bytes`.
pub fn decode(bytes: &[u8]) -> Result<Message, WireError> {
    let mut r = Reader::new(bytes);
    if r.take(4).map_err(|_| WireError::Magic)? != MAGIC {
        return Err(WireError::Magic);
    }
    let version = r.u8()?;
    if version != VERSION {
        return Err(WireError::Version(version));
    }
    let kind = r.u8()?;
    let (step, agent) = (r.u32()?, r.u32()?);
    let message = match kind {
        PLAN => {
            let terminal = r.f64s()?;
            let stop = match r.u8()? {
                0 => None,
                1 => Some(r.status()?),
                tag => {
                    return Err(WireError::Tag {
                        what: "optional stop",
                        tag,
                    })
                }
            };
            Message::Plan {
                step,
                report: PlanReport {
                    agent,
                    terminal,
                    stop,
                    candidate: r.f64s()?,
                },
            }
        }
        ESTIMATE => Message::Estimate {
            step,
            report: EstimateReport {
                agent,
                states: r.f64s()?,
                inputs: r.f64s()?,
                applied: r.f64s()?,
                commitment: r.f64s()?,
            },
        },
        other => return Err(WireError::Kind(other)),
    };
    r.finish()?;
    Ok(message)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn statuses() -> Vec<SolveStatus> {
        vec![
            SolveStatus::Solved,
            SolveStatus::InexactlyFeasible {
                group: Group::Guard,
                by: 1e-6,
            },
            SolveStatus::NotConverged { solves: 12, step: 0.5 },
            SolveStatus::Infeasible {
                group: Some(Group::Safety(SafetyForm::Dhcbf)),
                stage_zero: StageZeroFinding::NoSafeInput { psi: -1.0, hard: 2.0 },
            },
            SolveStatus::Infeasible {
                group: None,
                stage_zero: StageZeroFinding::LaterStages { psi: 0.25 },
            },
            SolveStatus::IterationLimit {
                group: Group::Terminal,
                by: 3.0,
            },
            SolveStatus::Violated {
                group: Group::StateBounds,
                by: 4.0,
            },
            SolveStatus::Failed(Failure::Conic(ConicFailure::NumericalError)),
            SolveStatus::Failed(Failure::NoEstimate),
            SolveStatus::Failed(Failure::Deadline),
        ]
    }

    #[test]
    fn messages_round_trip() {
        let mut messages = vec![Message::Estimate {
            step: 7,
            report: EstimateReport {
                agent: 2,
                states: vec![1.0, -2.5, f64::MIN_POSITIVE, 3.0],
                inputs: vec![0.5, -0.5],
                applied: vec![0.1, 0.2],
                commitment: vec![1.0, -2.5, 1.5, -2.0],
            },
        }];
        for s in statuses() {
            messages.push(Message::Plan {
                step: 3,
                report: PlanReport {
                    agent: 1,
                    terminal: Vec::new(),
                    stop: Some(s),
                    candidate: Vec::new(),
                },
            });
        }
        for m in messages {
            assert_eq!(decode(&encode(&m)), Ok(m));
        }
    }

    #[test]
    fn malformed_bytes_are_rejected_with_a_reason() {
        let m = encode(&Message::Plan {
            step: 0,
            report: PlanReport {
                agent: 0,
                terminal: vec![1.0; 4],
                stop: None,
                candidate: vec![0.5; 6],
            },
        });
        assert_eq!(decode(b"XXXX"), Err(WireError::Magic));
        assert_eq!(decode(&[]), Err(WireError::Magic));
        let mut old = m.clone();
        old[4] = 0;
        assert_eq!(decode(&old), Err(WireError::Version(0)));
        let mut kind = m.clone();
        kind[5] = 9;
        assert_eq!(decode(&kind), Err(WireError::Kind(9)));
        assert_eq!(decode(&m[..m.len() - 3]), Err(WireError::Truncated(3)));
        let mut long = m.clone();
        long.push(0);
        assert_eq!(decode(&long), Err(WireError::Trailing(1)));
        // A length that claims more than the message holds allocates nothing.
        let mut huge = m.clone();
        huge[14..18].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(decode(&huge), Err(WireError::Truncated(_))));
        // Every prefix of a message is an error, never a panic.
        for n in 0..m.len() {
            assert!(decode(&m[..n]).is_err());
        }
    }
}
