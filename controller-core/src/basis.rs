//! Normalised Gaussian basis functions (paper, eq. 4):
//! g_m(t) = Ψ_m(t) / Σ_j Ψ_j(t), Ψ_m(t) = exp(−(t − c_m)² / (2σ_m²)).
//!
//! Centres are equally spaced over the phase interval, ends included; the width follows from the
//! spacing so that neighbouring Gaussians cross at half height, σ = Δc / (2·√(2·ln 2)), times a
//! configurable scale. One basis function is the constant 1: a scalar policy parameter.
//!
//! The learner computes PI²'s g vectors with this same code, so that what is learned and what is
//! played back cannot drift apart.

/// Most basis functions one policy dimension may have.
pub const MAX_BASIS: usize = 16;

/// Why a basis cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BasisError {
    /// No basis functions, or more than [`MAX_BASIS`].
    Count,
    /// The interval is empty, reversed or not finite.
    Interval,
    /// The width scale is not positive and finite.
    Width,
}

/// M normalised Gaussians equally spaced over `[start, end]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussianBasis {
    start: f64,
    end: f64,
    count: usize,
    width_scale: f64,
}

impl GaussianBasis {
    /// `count` Gaussians over `[start, end]` with the default width (half-height crossing).
    pub fn new(start: f64, end: f64, count: usize) -> Result<Self, BasisError> {
        Self::with_width(start, end, count, 1.0)
    }

    /// As [`GaussianBasis::new`] with the width multiplied by `width_scale`.
    pub fn with_width(
        start: f64,
        end: f64,
        count: usize,
        width_scale: f64,
    ) -> Result<Self, BasisError> {
        if count == 0 || count > MAX_BASIS {
            return Err(BasisError::Count);
        }
        if !(start.is_finite() && end.is_finite()) || (count > 1 && end <= start) {
            return Err(BasisError::Interval);
        }
        if !(width_scale.is_finite() && width_scale > 0.0) {
            return Err(BasisError::Width);
        }
        Ok(Self {
            start,
            end,
            count,
            width_scale,
        })
    }

    /// One constant basis function: a scalar parameter.
    pub const fn constant() -> Self {
        Self {
            start: 0.0,
            end: 0.0,
            count: 1,
            width_scale: 1.0,
        }
    }

    /// Number of basis functions M.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The phase interval `(start, end)`.
    pub fn interval(&self) -> (f64, f64) {
        (self.start, self.end)
    }

    /// The width scale.
    pub fn width_scale(&self) -> f64 {
        self.width_scale
    }

    /// Centre c_m of basis function `m`.
    pub fn centre(&self, m: usize) -> f64 {
        if self.count == 1 {
            return self.start;
        }
        self.start + (self.end - self.start) * m as f64 / (self.count - 1) as f64
    }

    /// Width σ (the same for all functions).
    pub fn sigma(&self) -> f64 {
        if self.count == 1 {
            return f64::INFINITY;
        }
        let spacing = (self.end - self.start) / (self.count - 1) as f64;
        self.width_scale * spacing / (2.0 * libm::sqrt(2.0 * core::f64::consts::LN_2))
    }

    /// Writes g(t) into `out[..M]` and returns M. `out` must hold at least M values; a shorter
    /// slice receives only its length's worth. A non-finite `t` is treated as the interval start.
    ///
    /// The exponents are shifted by their maximum before `exp`, which leaves the normalised
    /// values unchanged but keeps them defined far outside the interval (where every Ψ_m would
    /// underflow to zero).
    pub fn eval(&self, t: f64, out: &mut [f64]) -> usize {
        let n = self.count.min(out.len());
        if self.count == 1 {
            if let Some(o) = out.first_mut() {
                *o = 1.0;
            }
            return n;
        }
        // far outside the interval the normalised values no longer change (the nearest end's
        // function is 1); clamping keeps (t − c)² from overflowing
        let span = self.end - self.start;
        let t = if t.is_finite() {
            t.clamp(self.start - 10.0 * span, self.end + 10.0 * span)
        } else {
            self.start
        };
        let inv = 1.0 / (2.0 * self.sigma() * self.sigma());
        let mut log_psi = [0.0f64; MAX_BASIS];
        let mut max = f64::NEG_INFINITY;
        for (m, l) in log_psi.iter_mut().enumerate().take(self.count) {
            let d = t - self.centre(m);
            *l = -d * d * inv;
            max = max.max(*l);
        }
        let mut psi = [0.0f64; MAX_BASIS];
        let mut sum = 0.0;
        for (p, l) in psi.iter_mut().zip(log_psi.iter()).take(self.count) {
            *p = libm::exp(*l - max);
            sum += *p;
        }
        for (o, p) in out.iter_mut().zip(psi.iter()).take(n) {
            *o = *p / sum;
        }
        n
    }

    /// a(t) = g(t)ᵀθ (eq. 1) for the first M weights of `theta`.
    pub fn apply(&self, t: f64, theta: &[f64]) -> f64 {
        let mut g = [0.0f64; MAX_BASIS];
        let n = self.eval(t, &mut g);
        g.iter().zip(theta.iter()).take(n).map(|(g, w)| g * w).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_to_one_and_peaks_at_centres() {
        let b = GaussianBasis::new(0.0, 0.3, 5).expect("valid");
        let mut g = [0.0; MAX_BASIS];
        for &t in &[-10.0, 0.0, 0.1, 0.3, 1e6, 1e300, -f64::MAX] {
            let n = b.eval(t, &mut g);
            assert_eq!(n, 5);
            assert!((g[..5].iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
        b.eval(0.15, &mut g);
        assert!(g[2] > g[1] && g[2] > g[3]);
    }

    #[test]
    fn constant_basis_is_one() {
        let b = GaussianBasis::constant();
        assert_eq!(b.apply(123.0, &[0.35]), 0.35);
    }

    #[test]
    fn rejects_bad_definitions() {
        assert_eq!(GaussianBasis::new(0.0, 0.3, 0), Err(BasisError::Count));
        assert_eq!(
            GaussianBasis::new(0.0, 0.3, MAX_BASIS + 1),
            Err(BasisError::Count)
        );
        assert_eq!(GaussianBasis::new(0.3, 0.0, 5), Err(BasisError::Interval));
        assert_eq!(
            GaussianBasis::with_width(0.0, 0.3, 5, 0.0),
            Err(BasisError::Width)
        );
    }
}
