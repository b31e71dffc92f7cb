//! Basis-function policies (paper, eq. 1 and 3): each policy dimension is a(φ) = g(φ)ᵀθ over a
//! phase φ (time t for the jumps, locomotion time η for hopping), and a scalar parameter is a
//! dimension with the constant basis. The parameters of all dimensions, concatenated in order,
//! are the vector PI² explores.

use crate::basis::{GaussianBasis, MAX_BASIS};

/// Most dimensions one policy may have.
pub const MAX_DIMS: usize = 4;
/// Most parameters one policy may have.
pub const MAX_PARAMS: usize = MAX_DIMS * MAX_BASIS;

/// Why a policy cannot be built or given parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolicyError {
    /// More than [`MAX_DIMS`] dimensions.
    TooManyDimensions,
    /// The parameter slice's length is not the policy's parameter count.
    ParameterCount {
        /// What the policy has.
        expected: usize,
        /// What was given.
        given: usize,
    },
    /// A parameter is NaN or infinite.
    NonFinite {
        /// Its index in the flat parameter vector.
        index: usize,
    },
}

impl core::fmt::Display for PolicyError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PolicyError::TooManyDimensions => {
                write!(f, "a policy has at most {MAX_DIMS} dimensions")
            }
            PolicyError::ParameterCount { expected, given } => {
                write!(
                    f,
                    "the policy has {expected} parameters, {given} were given"
                )
            }
            PolicyError::NonFinite { index } => {
                write!(f, "parameter {index} is not a finite number")
            }
        }
    }
}

/// One dimension: a basis and its weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolicyDim {
    /// The basis over the phase.
    pub basis: GaussianBasis,
    theta: [f64; MAX_BASIS],
}

impl PolicyDim {
    /// A dimension with all weights equal to `value` (a constant output).
    pub fn uniform(basis: GaussianBasis, value: f64) -> Self {
        Self {
            basis,
            theta: [value; MAX_BASIS],
        }
    }

    /// A scalar parameter.
    pub fn scalar(value: f64) -> Self {
        Self::uniform(GaussianBasis::constant(), value)
    }

    /// The weights θ.
    pub fn theta(&self) -> &[f64] {
        &self.theta[..self.basis.count()]
    }

    /// The output at phase `phase`.
    pub fn value(&self, phase: f64) -> f64 {
        self.basis.apply(phase, self.theta())
    }
}

/// A policy of up to [`MAX_DIMS`] dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    dims: heapless::Vec<PolicyDim, MAX_DIMS>,
}

impl Policy {
    /// A policy from its dimensions, in parameter order.
    pub fn new(dims: &[PolicyDim]) -> Result<Self, PolicyError> {
        let dims = heapless::Vec::from_slice(dims).map_err(|_| PolicyError::TooManyDimensions)?;
        Ok(Self { dims })
    }

    /// The dimensions.
    pub fn dims(&self) -> &[PolicyDim] {
        &self.dims
    }

    /// Output of dimension `dim` at `phase`; 0 for a dimension the policy does not have.
    pub fn value(&self, dim: usize, phase: f64) -> f64 {
        self.dims.get(dim).map_or(0.0, |d| d.value(phase))
    }

    /// Total number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.dims.iter().map(|d| d.basis.count()).sum()
    }

    /// Copies the flat parameter vector into `out`; returns how many were written.
    pub fn parameters(&self, out: &mut [f64]) -> usize {
        let mut n = 0;
        for d in &self.dims {
            for &w in d.theta() {
                if let Some(o) = out.get_mut(n) {
                    *o = w;
                    n += 1;
                }
            }
        }
        n
    }

    /// Sets all parameters from a flat vector; nothing changes unless all are valid.
    pub fn set_parameters(&mut self, params: &[f64]) -> Result<(), PolicyError> {
        let expected = self.parameter_count();
        if params.len() != expected {
            return Err(PolicyError::ParameterCount {
                expected,
                given: params.len(),
            });
        }
        if let Some(index) = params.iter().position(|p| !p.is_finite()) {
            return Err(PolicyError::NonFinite { index });
        }
        let mut rest = params;
        for d in self.dims.iter_mut() {
            let m = d.basis.count();
            let (mine, tail) = rest.split_at(m);
            d.theta[..m].copy_from_slice(mine);
            rest = tail;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jumpish() -> Policy {
        let b = GaussianBasis::new(0.0, 0.3, 5).expect("valid");
        Policy::new(&[
            PolicyDim::uniform(b, 1.0),
            PolicyDim::uniform(b, 2.0),
            PolicyDim::scalar(0.35),
        ])
        .expect("fits")
    }

    #[test]
    fn flat_parameters_round_trip() {
        let mut p = jumpish();
        assert_eq!(p.parameter_count(), 11);
        let v: [f64; 11] = core::array::from_fn(|i| i as f64);
        p.set_parameters(&v).expect("valid");
        let mut out = [0.0; MAX_PARAMS];
        assert_eq!(p.parameters(&mut out), 11);
        assert_eq!(&out[..11], &v);
        assert_eq!(p.value(2, 0.1), 10.0);
    }

    #[test]
    fn bad_parameters_change_nothing() {
        let mut p = jumpish();
        let before = p.clone();
        assert_eq!(
            p.set_parameters(&[0.0; 3]),
            Err(PolicyError::ParameterCount {
                expected: 11,
                given: 3
            })
        );
        let mut v = [0.0; 11];
        v[4] = f64::NAN;
        assert_eq!(
            p.set_parameters(&v),
            Err(PolicyError::NonFinite { index: 4 })
        );
        assert_eq!(p, before);
    }
}
