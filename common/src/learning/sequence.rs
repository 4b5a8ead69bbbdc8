//! Switching sequences: the phases `Accel | Cruise | Decel` of a bang-bang motion and the `s`
//! at which each ends, the `sddot` target of a phase, and a trial's [`Plan`].
//!
//! A trial is a list of phases, each ending at a given `s`; the last phase is `Decel` until
//! `sdot <= 0`. Single switch (paper section 3): `[Accel to s1, Cruise to s2, Decel]`. Multi
//! switch (section 4), split at a contact point `s_c`:
//! `[Accel to sa1, Cruise to sa2, Decel to s_c, Accel to sb1, Cruise to sb2, Decel]`.
//!
//! A phase may also end on a speed ([`Sequence::set_speed_end`]): it is left when `sdot`
//! falls to that speed, or at its `s` end, whichever comes first. The paper's law uses it for
//! "decelerate until the speed floor, then cruise on it" (see [`super::paper`]).

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Largest number of phases in a sequence.
pub const MAX_PHASES: usize = 12;

/// A phase of the bang-bang motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// `sddot` at its upper bound.
    Accel,
    /// `sddot = 0` (clamped into the bounds).
    Cruise,
    /// `sddot` at its lower bound.
    Decel,
}

/// A switching sequence: phases and the `s` at which each ends (the last one never ends).
/// Serialized as `{ phases: [..], ends: [..] }` with one end fewer than phases (JSON has no
/// infinity).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(into = "SequenceSpec", try_from = "SequenceSpec")]
pub struct Sequence {
    count: usize,
    phases: [Phase; MAX_PHASES],
    ends: [f64; MAX_PHASES],
    /// Speed at which each phase ends early (0: none).
    speeds: [f64; MAX_PHASES],
}

/// Errors building a sequence.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SequenceError {
    /// Too many or no phases.
    #[error("a sequence needs 1..={MAX_PHASES} phases, got {0}")]
    Count(usize),
    /// Phase ends must be non-decreasing.
    #[error("phase ends must be non-decreasing: phase {index} ends at {end} before {prev}")]
    Unordered { index: usize, end: f64, prev: f64 },
    /// The last phase must be a deceleration.
    #[error("the last phase must be Decel, got {0:?}")]
    LastNotDecel(Phase),
    /// A switch point is not finite.
    #[error("switch point {index} is not finite: {end}")]
    NotFinite { index: usize, end: f64 },
    /// A speed end is not a positive finite speed, or is set on the last phase.
    #[error(
        "phase {index}: a speed end must be finite and > 0 on a phase before the last, got {speed}"
    )]
    Speed { index: usize, speed: f64 },
}

/// Serialized form of a [`Sequence`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceSpec {
    /// Phases in order.
    pub phases: Vec<Phase>,
    /// End of every phase but the last.
    pub ends: Vec<f64>,
    /// Speed end of every phase but the last (0: none); empty when there is none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub speeds: Vec<f64>,
}

impl From<Sequence> for SequenceSpec {
    fn from(s: Sequence) -> Self {
        let speeds = &s.speeds[..s.count - 1];
        Self {
            phases: s.phases[..s.count].to_vec(),
            ends: s.ends[..s.count - 1].to_vec(),
            speeds: if speeds.iter().any(|v| *v > 0.0) {
                speeds.to_vec()
            } else {
                Vec::new()
            },
        }
    }
}

impl TryFrom<SequenceSpec> for Sequence {
    type Error = SequenceError;
    fn try_from(spec: SequenceSpec) -> Result<Self, Self::Error> {
        if spec.ends.len() + 1 != spec.phases.len() {
            return Err(SequenceError::Count(spec.phases.len()));
        }
        let pairs: Vec<(Phase, f64)> = spec
            .phases
            .iter()
            .enumerate()
            .map(|(i, p)| (*p, spec.ends.get(i).copied().unwrap_or(f64::INFINITY)))
            .collect();
        let mut seq = Sequence::new(&pairs)?;
        for (i, v) in spec.speeds.iter().enumerate() {
            if *v != 0.0 {
                seq.set_speed_end(i, *v)?;
            }
        }
        Ok(seq)
    }
}

impl Sequence {
    /// A sequence from `(phase, end)` pairs; the last pair's end is ignored (runs until stop).
    pub fn new(spec: &[(Phase, f64)]) -> Result<Self, SequenceError> {
        if spec.is_empty() || spec.len() > MAX_PHASES {
            return Err(SequenceError::Count(spec.len()));
        }
        let mut seq = Self {
            count: spec.len(),
            phases: [Phase::Decel; MAX_PHASES],
            ends: [f64::INFINITY; MAX_PHASES],
            speeds: [0.0; MAX_PHASES],
        };
        for (i, &(p, e)) in spec.iter().enumerate() {
            seq.phases[i] = p;
            if i + 1 < spec.len() {
                if !e.is_finite() {
                    return Err(SequenceError::NotFinite { index: i, end: e });
                }
                if i > 0 && e < seq.ends[i - 1] {
                    return Err(SequenceError::Unordered {
                        index: i,
                        end: e,
                        prev: seq.ends[i - 1],
                    });
                }
                seq.ends[i] = e;
            }
        }
        let last = seq.phases[spec.len() - 1];
        if last != Phase::Decel {
            return Err(SequenceError::LastNotDecel(last));
        }
        Ok(seq)
    }

    /// `[Accel to s1, Cruise to s2, Decel]`.
    pub fn single(s1: f64, s2: f64) -> Result<Self, SequenceError> {
        Self::new(&[
            (Phase::Accel, s1),
            (Phase::Cruise, s2),
            (Phase::Decel, f64::INFINITY),
        ])
    }

    /// Number of phases.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Never empty.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Phase `i` and its end.
    pub fn phase(&self, i: usize) -> (Phase, f64) {
        (self.phases[i], self.ends[i])
    }

    /// Index of the phase active at `s` at or after phase `from` (phases are left when `s`
    /// reaches their end; the index never goes back within a trial). Speed ends are ignored:
    /// see [`Self::phase_index_at`].
    pub fn phase_index(&self, s: f64, from: usize) -> usize {
        let mut i = from.min(self.count - 1);
        while i + 1 < self.count && s >= self.ends[i] {
            i += 1;
        }
        i
    }

    /// Index of the phase active at the state `(s, sdot)` at or after phase `from`: a phase is
    /// left when `s` reaches its end or `sdot` falls to its speed end.
    pub fn phase_index_at(&self, s: f64, sdot: f64, from: usize) -> usize {
        let mut i = from.min(self.count - 1);
        while i + 1 < self.count && (s >= self.ends[i] || self.leaves_on_speed(i, sdot)) {
            i += 1;
        }
        i
    }

    /// Whether phase `i` ends at the speed `sdot` (it has a speed end at or above it, to a
    /// relative 1e-9: a cruise held at the speed leaves it).
    pub fn leaves_on_speed(&self, i: usize, sdot: f64) -> bool {
        i < self.count && self.speeds[i] > 0.0 && sdot <= self.speeds[i] * (1.0 + 1e-9)
    }

    /// Makes phase `i` (not the last) also end when `sdot` falls to `speed`.
    pub fn set_speed_end(&mut self, i: usize, speed: f64) -> Result<(), SequenceError> {
        if i + 1 >= self.count || !speed.is_finite() || speed <= 0.0 {
            return Err(SequenceError::Speed { index: i, speed });
        }
        self.speeds[i] = speed;
        Ok(())
    }

    /// The speed end of phase `i`, if it has one.
    pub fn speed_end(&self, i: usize) -> Option<f64> {
        (i < self.count && self.speeds[i] > 0.0).then(|| self.speeds[i])
    }

    /// The finite switch points (phase ends).
    pub fn switch_points(&self) -> impl Iterator<Item = f64> + '_ {
        self.ends[..self.count - 1].iter().copied()
    }
}

/// The `sddot` target of a phase, given the admissible interval `[lo, hi]` at the current
/// state. When the interval is empty (the state is above the MVC: contact) the law brakes as
/// hard as the rows allow, `min(lo, hi)`, and the caller records the contact.
pub fn phase_target(phase: Phase, lo: f64, hi: f64) -> f64 {
    if lo > hi {
        return lo.min(hi);
    }
    match phase {
        Phase::Accel => hi,
        Phase::Decel => lo,
        Phase::Cruise => 0.0f64.clamp(lo, hi),
    }
}

/// What a trial executes: a switching sequence (integrated on the model into a nominal
/// phase-plane curve by the controller) or a ready phase-plane profile (the seeded learner's
/// time-optimal plans).
#[derive(Debug, Clone, PartialEq)]
pub enum Plan {
    /// Bang-bang phases.
    Sequence(Sequence),
    /// `sdot^2 = x[i]` at `s[i]`, rest to rest, and the switching structure it has.
    Profile {
        s: Vec<f64>,
        x: Vec<f64>,
        sequence: Sequence,
    },
}

impl Plan {
    /// The switching sequence (for phases, switch points and tables).
    pub fn sequence(&self) -> Sequence {
        match self {
            Plan::Sequence(s) => *s,
            Plan::Profile { sequence, .. } => *sequence,
        }
    }
}
