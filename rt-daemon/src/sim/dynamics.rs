//! Rigid-body dynamics of the leg in reduced coordinates q = [x, z, φ_hip, φ_knee]
//! (`design/model.md`): M(q)·q̈ + h(q, q̇) = Q, with the mass matrix and the velocity-product
//! terms written out from the segment Jacobians (planar, so the rotational Jacobians are
//! constant and only the point masses contribute to h). The motors are separate scalar
//! equations in [`super::Simulator`].

use super::model::Model;

/// Mass and geometry constants the dynamics need, taken from a [`Model`] once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    m_total: f64,
    m1: f64,
    m2: f64,
    l1: f64,
    l2: f64,
    d1: f64,
    d2: f64,
    i1: f64,
    i2: f64,
    g: f64,
    m_base: f64,
}

/// Sines and cosines of one configuration, computed once per substep.
#[derive(Debug, Clone, Copy)]
pub struct Trig {
    /// sin φ_hip, cos φ_hip.
    pub s1: f64,
    /// cos φ_hip.
    pub c1: f64,
    /// sin(φ_hip + φ_knee).
    pub s12: f64,
    /// cos(φ_hip + φ_knee).
    pub c12: f64,
    /// cos φ_knee.
    pub ck: f64,
}

impl Trig {
    /// For joint angles `hip`, `knee`.
    pub fn new(hip: f64, knee: f64) -> Self {
        let (s1, c1) = hip.sin_cos();
        let (s12, c12) = (hip + knee).sin_cos();
        Self {
            s1,
            c1,
            s12,
            c12,
            // cos φ_knee = cos((φh + φk) − φh), from the sines and cosines at hand
            ck: c12 * c1 + s12 * s1,
        }
    }
}

impl Inertia {
    /// From a model.
    pub fn new(m: &Model) -> Self {
        Self {
            m_total: m.total_mass_kg(),
            m1: m.thigh.mass_kg,
            m2: m.shank.mass_kg,
            l1: m.thigh.length_m,
            l2: m.shank.length_m,
            d1: m.thigh.com_m,
            d2: m.shank.com_m,
            i1: m.thigh.inertia_kgm2,
            i2: m.shank.inertia_kgm2,
            g: m.gravity_mps2,
            m_base: m.base.mass_kg,
        }
    }

    /// The symmetric 4×4 mass matrix M(q).
    pub fn mass_matrix(&self, t: &Trig) -> [[f64; 4]; 4] {
        let Self {
            m_total,
            m1,
            m2,
            l1,
            d1,
            d2,
            i1,
            i2,
            ..
        } = *self;
        let m02 = m1 * d1 * t.c1 + m2 * (l1 * t.c1 + d2 * t.c12);
        let m03 = m2 * d2 * t.c12;
        let m12 = m1 * d1 * t.s1 + m2 * (l1 * t.s1 + d2 * t.s12);
        let m13 = m2 * d2 * t.s12;
        let m22 = m1 * d1 * d1 + i1 + m2 * (l1 * l1 + d2 * d2 + 2.0 * l1 * d2 * t.ck) + i2;
        let m23 = m2 * (d2 * d2 + l1 * d2 * t.ck) + i2;
        let m33 = m2 * d2 * d2 + i2;
        [
            [m_total, 0.0, m02, m03],
            [0.0, m_total, m12, m13],
            [m02, m12, m22, m23],
            [m03, m13, m23, m33],
        ]
    }

    /// Generalised forces of gravity and the velocity-product terms, −h(q, q̇) + Q_gravity.
    pub fn bias_and_gravity(&self, t: &Trig, dhip: f64, dknee: f64) -> [f64; 4] {
        let Self {
            m_total,
            m1,
            m2,
            l1,
            d1,
            d2,
            g,
            ..
        } = *self;
        let w1 = dhip * dhip;
        let w2 = (dhip + dknee) * (dhip + dknee);
        // centripetal accelerations of the two centres of mass
        let a1x = -d1 * t.s1 * w1;
        let a1z = d1 * t.c1 * w1;
        let a2x = -l1 * t.s1 * w1 - d2 * t.s12 * w2;
        let a2z = l1 * t.c1 * w1 + d2 * t.c12 * w2;
        let h0 = m1 * a1x + m2 * a2x;
        let h1 = m1 * a1z + m2 * a2z;
        // the thigh's own term vanishes: its centripetal acceleration is along the thigh
        let h2 = m2 * ((l1 * t.c1 + d2 * t.c12) * a2x + (l1 * t.s1 + d2 * t.s12) * a2z);
        let h3 = m2 * d2 * (t.c12 * a2x + t.s12 * a2z);
        let g1 = -m_total * g;
        let g2 = -g * (m1 * d1 * t.s1 + m2 * (l1 * t.s1 + d2 * t.s12));
        let g3 = -g * m2 * d2 * t.s12;
        [-h0, g1 - h1, g2 - h2, g3 - h3]
    }

    /// Kinetic energy ½·q̇ᵀM q̇, J.
    pub fn kinetic_energy(&self, t: &Trig, dq: &[f64; 4]) -> f64 {
        let m = self.mass_matrix(t);
        let mut e = 0.0;
        for i in 0..4 {
            for j in 0..4 {
                e += dq[i] * m[i][j] * dq[j];
            }
        }
        0.5 * e
    }

    /// Gravitational potential energy of base and segments, J (zero at z = 0).
    pub fn potential_energy(&self, t: &Trig, z: f64) -> f64 {
        let Self {
            m1,
            m2,
            l1,
            d1,
            d2,
            g,
            m_base,
            ..
        } = *self;
        let z1 = z - d1 * t.c1;
        let z2 = z - l1 * t.c1 - d2 * t.c12;
        g * (m_base * z + m1 * z1 + m2 * z2)
    }

    /// Foot centre relative to the hip, m.
    pub fn foot_centre(&self, t: &Trig) -> (f64, f64) {
        (
            self.l1 * t.s1 + self.l2 * t.s12,
            -self.l1 * t.c1 - self.l2 * t.c12,
        )
    }

    /// Rows of the foot centre's Jacobian in the joint columns: (∂x/∂φh, ∂x/∂φk, ∂z/∂φh, ∂z/∂φk).
    pub fn foot_jacobian(&self, t: &Trig) -> [f64; 4] {
        let (l1, l2) = (self.l1, self.l2);
        [
            l1 * t.c1 + l2 * t.c12,
            l2 * t.c12,
            l1 * t.s1 + l2 * t.s12,
            l2 * t.s12,
        ]
    }
}

/// Solves M·a = b for a symmetric positive definite 4×4 M by Cholesky (no allocation). With
/// `lock_first`, the first coordinate is held (a₀ = 0) and the 3×3 rest is solved.
#[allow(clippy::needless_range_loop)] // index loops read like the textbook recurrences
pub fn solve_spd4(m: &[[f64; 4]; 4], b: &[f64; 4], lock_first: bool) -> [f64; 4] {
    let start = usize::from(lock_first);
    let mut l = [[0.0f64; 4]; 4];
    for i in start..4 {
        for j in start..=i {
            let mut s = m[i][j];
            for k in start..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                l[i][i] = s.max(f64::MIN_POSITIVE).sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; 4];
    for i in start..4 {
        let mut s = b[i];
        for k in start..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0f64; 4];
    for i in (start..4).rev() {
        let mut s = y[i];
        for k in i + 1..4 {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves() {
        let inertia = Inertia::new(&Model::default_model());
        let m = inertia.mass_matrix(&Trig::new(0.4, -1.1));
        let b = [1.0, -2.0, 0.5, 0.25];
        for lock in [false, true] {
            let x = solve_spd4(&m, &b, lock);
            let s = usize::from(lock);
            for i in s..4 {
                let r: f64 = (s..4).map(|j| m[i][j] * x[j]).sum();
                assert!((r - b[i]).abs() < 1e-12, "row {i}: {r} vs {}", b[i]);
            }
        }
    }
}
