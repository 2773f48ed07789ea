//! Per-step flags and the crate's `Copy` error types.

/// What happened in one controller step, as a bit set that fits a wire message.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Flags(pub u16);

impl Flags {
    /// Ĵ was near-singular: the damped least-squares inverse was used.
    pub const SINGULAR: Flags = Flags(1 << 0);
    /// At least one joint torque was clipped to its limit.
    pub const SATURATED: Flags = Flags(1 << 1);
    /// A measurement or reference held a NaN or an infinity.
    pub const NON_FINITE_INPUT: Flags = Flags(1 << 2);
    /// The law produced a non-finite torque (it was replaced).
    pub const NON_FINITE_OUTPUT: Flags = Flags(1 << 3);
    /// The torque is the fallback (gravity compensation, or zero if q itself is not finite).
    pub const FALLBACK: Flags = Flags(1 << 4);
    /// Safety layer: the torque-rate limit changed the torque.
    pub const RATE_LIMITED: Flags = Flags(1 << 5);
    /// Safety layer: the command was rejected (non-finite or over the torque limit).
    pub const REJECTED: Flags = Flags(1 << 6);
    /// Safety layer: no acceptable command this sample; the last torque was held.
    pub const HELD: Flags = Flags(1 << 7);
    /// Safety layer: the safe stop (gravity compensation and joint damping) was applied.
    pub const SAFE_STOP: Flags = Flags(1 << 8);
    /// Safety layer: the divergence reflex tripped this sample.
    pub const REFLEX: Flags = Flags(1 << 9);
    /// Safety layer: a joint was outside its position range or over its speed limit.
    pub const LIMIT: Flags = Flags(1 << 10);
    /// Safety layer: it left a safe stop this sample.
    pub const REARMED: Flags = Flags(1 << 11);
    /// Controller: the plant reported its safe stop; the reference is paused.
    pub const PAUSED: Flags = Flags(1 << 12);
    /// Controller: the online estimate of the Jacobian error set λ (paper law) or corrected
    /// Ĵ (computed torque) this step.
    pub const ADAPTED: Flags = Flags(1 << 13);
    /// Controller: the step's Ĵ was the learned one (the tool offset of `estimate::tool`, or
    /// the Broyden correction of `estimate::broyden`, once converged; computed torque only).
    pub const LEARNED: Flags = Flags(1 << 14);

    /// No flag set.
    pub const fn empty() -> Self {
        Flags(0)
    }
    /// True when no flag is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// True when every flag of `other` is set in `self`.
    pub const fn contains(self, other: Flags) -> bool {
        self.0 & other.0 == other.0
    }
    /// Sets the flags of `other`.
    pub fn insert(&mut self, other: Flags) {
        self.0 |= other.0;
    }
    /// The raw bits.
    pub const fn bits(self) -> u16 {
        self.0
    }
}

impl core::ops::BitOr for Flags {
    type Output = Flags;
    fn bitor(self, rhs: Flags) -> Flags {
        Flags(self.0 | rhs.0)
    }
}

/// Why a step fell back to its defined output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepError {
    /// The named input (a measurement or reference field) was not finite.
    NonFiniteInput(&'static str),
    /// The law's torque was not finite although every input was.
    NonFiniteOutput,
}

impl StepError {
    /// A stable numeric code, for logs and wire messages (0 means no error).
    pub const fn code(self) -> u16 {
        match self {
            StepError::NonFiniteInput(_) => 1,
            StepError::NonFiniteOutput => 2,
        }
    }
}

impl core::fmt::Display for StepError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StepError::NonFiniteInput(field) => write!(f, "non-finite input `{field}`"),
            StepError::NonFiniteOutput => f.write_str("non-finite torque from the law"),
        }
    }
}

impl core::error::Error for StepError {}

/// A configuration value that cannot be used, naming the field and the rule it breaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// The field, as the scenario file names it.
    pub field: &'static str,
    /// The rule it breaks.
    pub reason: &'static str,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.field, self.reason)
    }
}

impl core::error::Error for ConfigError {}
