//! Fast, deterministic evaluator of gravelbed's porosity surrogate in its folded form.
//!
//! `gravelbed.surrogate.fold_network` turns an ensemble of K one-hidden-layer logistic networks
//! (with the input scaler and target scaling) into one network
//!
//! ```text
//! y[n, m] = sum_j tanh( sum_i X[n, i] A[i, j] + c[j] ) B[j, m] + d[m]
//! ```
//!
//! (X: n rows of p inputs; A: p x H with H = K * hidden; B: H x m). This crate evaluates it on
//! row-major `f64` slices.
//!
//! Why a crate of its own: numpy's `tanh` costs about 50 ns per value on the project's machine
//! and how fast it is depends on how a numpy build vectorises that one function; the surrogate
//! must predict at least 1e7 rows/s. Here
//!
//! * the network is evaluated in its logistic form (tanh(t) = 2 logistic(2t) - 1, folded into
//!   the weights once, see [`FoldedNet`]) with a branch-free, division-free [`logistic`]
//!   (Cody-Waite exponential with a 16-entry table of 2^(j/16) and a degree-5 polynomial,
//!   polynomial reciprocal refined by multiply-adds; max absolute error 3.4e-16) that vectorises
//!   like any arithmetic;
//! * rows are evaluated in tiles of 16 rows x 8 hidden units (AVX-512: 16 accumulators, enough to
//!   fill both FMA ports) or 8 x 4 (AVX2) held in registers (explicit intrinsics: each input
//!   vector is loaded once per unit group), with fused multiply-adds;
//! * an input that is zero in every row of a tile is skipped in the first layer (it adds exactly
//!   nothing: the same bits; most class fractions of a narrow GSD are zero);
//! * the second layer skips the zeros of the block-diagonal B that `fold_network` builds for the
//!   members (each output reads only the range of hidden units holding its nonzero weights) and
//!   runs group by group right after the activation (no buffer of hidden values);
//! * the same code is compiled three times (portable x86-64 = SSE2, AVX2 + FMA, AVX-512F; see
//!   [`Kernel`]) and the widest the CPU has is picked at run time, so no `target-cpu` flag is
//!   needed and the library runs on any x86-64 (and any other architecture, portably);
//! * row chunks of [`CHUNK_ROWS`] run in parallel on the current rayon pool;
//! * in [`Precision::F32`] (what `gravelbed` predicts with by default) the first layer and the
//!   activation run in single precision, with an f32 logistic (exponential by a degree-5
//!   polynomial and `vscalefps`, reciprocal by `vrcp14ps` and one Newton step; a division in the
//!   AVX2 and portable kernels). On AVX-512 the hidden units lie in the lanes (16 units per
//!   register, a row's inputs converted 8 at a time and broadcast, blocks of 8 rows x 3 unit
//!   registers in 24 accumulators, zero inputs of a block skipped), and each output is summed in
//!   f32 over its units (lane-masked) and over the 16 lanes by a fixed tree, 16 rows at once;
//!   AVX2 and portable keep tiles of rows x 8 units, the output sum in f32 within a group of 16
//!   units and in f64 across groups. Inputs are rounded to f32 (so values beyond f32's range,
//!   |x| > 3.4e38, overflow), the output bias and outputs are f64. On the shipped model the
//!   AVX-512 outputs are within 1.7e-8 (mean) and 3.3e-8 (members) of the f64 kernels (training
//!   rows and mixtures, 2e5 rows each), at about 70 ns per row on one core against 105-140 for the
//!   earlier rows-in-lanes tiles. [`Precision::F64`] keeps the double-precision kernels (the
//!   reference of the tests here, and `precision="f64"` in Python).
//! * [`Predict`] runs a whole sample-level prediction (input checks, training-range count,
//!   applicability-domain flag, network) chunk by chunk while the chunk is in L2 (module
//!   [`predict`]).
//!
//! (The vectorised [`tanh`] of the earlier evaluator stays available, with its accuracy tests.)
//!
//! The crate also holds the checks that run on every prediction of a sample-level model: the
//! one-pass input checks ([`checks`]) and the applicability domain's exact, pruned
//! nearest-training-row distance ([`domain`]).
//!
//! Determinism: every row is computed by the same sequence of IEEE-754 operations (fused
//! multiply-adds written out explicitly; Rust never fuses or reorders on its own), with no
//! operation mixing rows. The result of a row is therefore bit-identical whatever the chunking,
//! the thread count, the position of the row in its tile, and the kernel among AVX2 and AVX-512;
//! the portable kernel on x86-64 (no FMA) differs from them by rounding only (<= 1e-14 in the
//! tests). In f32 the same holds per kernel (any thread count, chunking, position), AVX2 and the
//! portable kernel with FMA give the same bits, and AVX-512 differs from them by the rounding of
//! its reciprocal and the order of its output sums (<= 1e-5 asserted on random networks). The
//! tests check all of these.
//!
//! ```
//! use gravelbed_surrogate::FoldedNet;
//! // one input, two hidden units, one output: y = tanh(x + 0) * 1 + tanh(-x + 0) * 1 + 0.5 = 0.5
//! let net = FoldedNet::new(&[1.0, -1.0], [1, 2], &[0.0, 0.0], &[1.0, 1.0], [2, 1], &[0.5]).unwrap();
//! let mut y = [0.0; 3];
//! net.forward(&[0.3, -2.0, 7.0], &mut y).unwrap();
//! assert!(y.iter().all(|v| (v - 0.5).abs() < 1e-15));
//! ```

//! One module per job: [`activation`](crate::tanh) (`tanh`, `logistic`), `error` ([`EvalError`]),
//! `kernel` ([`Kernel`] and the tiled evaluator compiled per instruction set), `kernel32` (the
//! f32 evaluator and [`logistic32`]), `net`
//! ([`FoldedNet`]: weights, shape checks, forward pass), [`checks`], [`domain`] and [`predict`]
//! (the fused prediction); every public name is re-exported here.

mod activation;
pub mod checks;
pub mod domain;
mod error;
mod kernel;
mod kernel32;
mod net;
pub mod predict;

pub use activation::{logistic, logistic_with, tanh, EXP2_16THS};
pub use checks::{check_inputs, check_inputs_with, InputProblem, InputSummary};
pub use domain::{DomainCheck, DomainIndex, FlagStats, SearchStats};
pub use error::EvalError;
pub use kernel::Kernel;
pub use kernel32::{logistic32, logistic32_with};
pub use net::{FoldedNet, Precision};
pub use predict::{Predict, PredictSummary};

/// Rows evaluated together by one tile of the AVX-512 kernel (the AVX2 kernel's tiles have 8, the
/// portable one's 4): the innermost dimension, two AVX-512 registers per hidden unit.
pub const BLOCK_ROWS: usize = 16;

/// Rows per parallel task (a multiple of [`BLOCK_ROWS`]); inputs of at most this many rows are
/// evaluated on the calling thread without waking the pool.
pub const CHUNK_ROWS: usize = 2048;

const _: () = assert!(CHUNK_ROWS.is_multiple_of(BLOCK_ROWS));
