//! Test data shared by the crate's tests: a fixed xorshift64 generator, so that a failure
//! reproduces. Used by the integration tests (`mod common;`) and by the unit tests of
//! `src/domain/bound.rs` (through `#[path]`), one home for all of them.
#![allow(dead_code)] // each test uses its own subset

/// xorshift64 (fixed, so that a failure reproduces); the seed must not be 0.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform on [0, 1), 53 bits.
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller, one value per call).
    pub fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// Uniform integer in 0..n (n >= 1).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }
}
