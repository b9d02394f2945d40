//! `core_round_trip_ns`: how long a cache line takes to go from one core to another and back on
//! this machine, for the benchmarks' records (`benchmarks/peers.py`).
//!
//! Why: on a virtual machine the host places the guest's cores on physical cores that may share
//! a cache complex (a round trip of ~80 ns on the 2-vCPU AMD EPYC guest of session 17) or sit on
//! different chiplets (~330 ns), and moves them from one minute to the next. Independent work on
//! each core runs at the same speed either way, but one simulation on two threads shares lines
//! between the cores every step: its two-thread figures (and any thread speed-up) are only
//! comparable between runs with the same placement, which steal time does not show.
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// One cache line (64 B) holding the ping-pong counter, so no other data shares it.
#[repr(align(64))]
struct Line(AtomicU64);

/// Spins before a waiting side yields its core (a machine with one free core would otherwise
/// spin away the other side's time slice on every round trip).
const SPINS_BEFORE_YIELD: u32 = 1 << 12;

/// Waits until the counter reads `value`.
fn wait_for(line: &Line, value: u64) {
    let mut spins = 0u32;
    while line.0.load(Ordering::Acquire) != value {
        spins += 1;
        if spins < SPINS_BEFORE_YIELD {
            std::hint::spin_loop();
        } else {
            std::thread::yield_now();
        }
    }
}

/// Median over `batches` of the mean round trip of `round_trips` ping-pongs between this thread
/// and a second one, ns: each side waits (spinning, yielding after a while) for the other's
/// increment of one shared counter. The operating system puts the two spinning threads on two
/// different cores when it has them; on a busy machine a descheduled side shows as a long
/// batch, which the median leaves out unless most batches are hit.
#[pyfunction]
#[pyo3(signature = (round_trips=20_000, batches=9))]
pub(crate) fn core_round_trip_ns(
    py: Python<'_>,
    round_trips: u64,
    batches: usize,
) -> PyResult<f64> {
    if round_trips == 0 || batches == 0 {
        return Err(PyValueError::new_err(
            "core_round_trip_ns: `round_trips` and `batches` must be >= 1",
        ));
    }
    let means = py.detach(|| {
        let line = Line(AtomicU64::new(0));
        let total = round_trips * batches as u64;
        std::thread::scope(|s| {
            s.spawn(|| {
                // the other side: answer every odd value with the next even one
                for k in 0..total {
                    wait_for(&line, 2 * k + 1);
                    line.0.store(2 * k + 2, Ordering::Release);
                }
            });
            let mut means = Vec::with_capacity(batches);
            for b in 0..batches as u64 {
                let t = Instant::now();
                for k in b * round_trips..(b + 1) * round_trips {
                    line.0.store(2 * k + 1, Ordering::Release);
                    wait_for(&line, 2 * k + 2);
                }
                means.push(t.elapsed().as_secs_f64() * 1e9 / round_trips as f64);
            }
            means
        })
    });
    let mut means = means;
    means.sort_by(f64::total_cmp);
    Ok(means[means.len() / 2])
}
