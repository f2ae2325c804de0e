//! Second-order Taylor jets along one parameter, used to differentiate the
//! projection exactly along a trajectory: for `p(t) = p + V t + α t²/2`,
//! `π(p(t))` evaluated on jets yields `u`, `u̇ = J·V` and `ü = J·α + J̇·V`
//! with no finite differences.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// `f(t) ≈ v + d1 t + d2 t²/2` — value, first and second derivative.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet2 {
    pub v: f64,
    pub d1: f64,
    pub d2: f64,
}

impl Jet2 {
    pub const fn new(v: f64, d1: f64, d2: f64) -> Self {
        Self { v, d1, d2 }
    }
    pub const fn constant(v: f64) -> Self {
        Self { v, d1: 0.0, d2: 0.0 }
    }
    pub fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        // (√f)' = f'/(2√f);  (√f)'' = f''/(2√f) − f'²/(4 f√f)
        Self { v: s, d1: self.d1 / (2.0 * s), d2: self.d2 / (2.0 * s) - self.d1 * self.d1 / (4.0 * self.v * s) }
    }
}

impl Add for Jet2 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.v + o.v, self.d1 + o.d1, self.d2 + o.d2)
    }
}
impl Sub for Jet2 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.v - o.v, self.d1 - o.d1, self.d2 - o.d2)
    }
}
impl Neg for Jet2 {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.v, -self.d1, -self.d2)
    }
}
impl Mul for Jet2 {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self::new(self.v * o.v, self.d1 * o.v + self.v * o.d1, self.d2 * o.v + 2.0 * self.d1 * o.d1 + self.v * o.d2)
    }
}
impl Mul<f64> for Jet2 {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self::new(self.v * k, self.d1 * k, self.d2 * k)
    }
}
impl Add<f64> for Jet2 {
    type Output = Self;
    fn add(self, k: f64) -> Self {
        Self::new(self.v + k, self.d1, self.d2)
    }
}
impl Div for Jet2 {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        // q = a/b: q' = (a' − q b')/b;  q'' = (a'' − 2 q' b' − q b'')/b
        let q = self.v / o.v;
        let q1 = (self.d1 - q * o.d1) / o.v;
        let q2 = (self.d2 - 2.0 * q1 * o.d1 - q * o.d2) / o.v;
        Self::new(q, q1, q2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jet_matches_closed_form_derivatives() {
        // f(t) = sqrt(1 + t + t²) / (2 + t) at t = 0.3
        let t = Jet2::new(0.3, 1.0, 0.0);
        let f = (t * t + t + 1.0).sqrt() / (t + 2.0);
        let g = |t: f64| (1.0 + t + t * t).sqrt() / (2.0 + t);
        let h = 1e-4;
        let d1 = (g(0.3 + h) - g(0.3 - h)) / (2.0 * h);
        let d2 = (g(0.3 + h) - 2.0 * g(0.3) + g(0.3 - h)) / (h * h);
        assert!((f.v - g(0.3)).abs() < 1e-15);
        assert!((f.d1 - d1).abs() < 1e-8, "{} vs {}", f.d1, d1);
        assert!((f.d2 - d2).abs() < 1e-5, "{} vs {}", f.d2, d2);
    }
}
