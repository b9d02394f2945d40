//! The surrogate evaluator's calls: `folded_forward` (the folded network, GIL released, a cached
//! pool per `threads`), `check_inputs`, the `DomainIndex` class, `checked_forward` (checks, range,
//! domain flag and network in one pass) and `folded_forward_kernel`.
use crate::EngineError;
use gravelbed_surrogate as surrogate;
use numpy::{AllowTypeChange, PyArray1, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::borrow::Cow;
use std::sync::{Arc, Mutex, OnceLock};

type FloatArray<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// `folded_forward` argument `name` as a row-major slice after checking it has `N` dimensions.
fn dense<'a, const N: usize>(
    a: &'a FloatArray<'_>,
    name: &str,
    want: &str,
) -> PyResult<([usize; N], Cow<'a, [f64]>)> {
    let shape: [usize; N] = a.shape().try_into().map_err(|_| {
        PyValueError::new_err(format!(
            "folded_forward: `{name}`: expected a {N}-D array of shape {want}, got shape {:?}",
            a.shape()
        ))
    })?;
    // as_slice also accepts Fortran order; the evaluator needs C (row-major) order
    let data = match a.as_slice() {
        Ok(s) if a.is_c_contiguous() => Cow::Borrowed(s),
        _ => Cow::Owned(a.as_array().iter().copied().collect()),
    };
    Ok((shape, data))
}

/// Thread pools of `folded_forward(threads=k)` by k, kept for later calls.
type PoolCache = Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>>;

/// The pool of `threads` workers for `folded_forward` (built on first use).
fn eval_pool(threads: usize) -> PyResult<Arc<rayon::ThreadPool>> {
    static POOLS: OnceLock<PoolCache> = OnceLock::new();
    let mut pools = POOLS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if let Some((_, p)) = pools.iter().find(|(k, _)| *k == threads) {
        return Ok(p.clone());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map(Arc::new)
        .map_err(|e| EngineError::new_err(format!("could not start the thread pool: {e}")))?;
    pools.push((threads, pool.clone()));
    Ok(pool)
}

/// y = tanh(X A + c) B + d of the folded surrogate, (n, m) float64 (see crates/surrogate).
/// `precision`: "f64" (the default, the reference kernels) or "f32" (single-precision first layer
/// and activation, crates/surrogate `kernel32`; outputs within a few 1e-7 of "f64").
#[pyfunction]
#[pyo3(signature = (X, A, c, B, d, threads=None, precision="f64"))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub(crate) fn folded_forward<'py>(
    py: Python<'py>,
    X: FloatArray<'py>,
    A: FloatArray<'py>,
    c: FloatArray<'py>,
    B: FloatArray<'py>,
    d: FloatArray<'py>,
    threads: Option<usize>,
    precision: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let err = |e: surrogate::EvalError| PyValueError::new_err(format!("folded_forward: {e}"));
    let precision = parse_precision("folded_forward", precision)?;
    let (x_shape, x, net) = folded_net("folded_forward", &X, &A, &c, &B, &d)?;
    let mut y = vec![0.0f64; x_shape[0] * net.outputs()];
    let kernel = surrogate::Kernel::best();
    in_pool(py, threads, "folded_forward", || {
        net.forward_precision(precision, kernel, true, &x, &mut y)
    })?
    .map_err(err)?;
    Ok(PyArray1::from_vec(py, y)
        .reshape([x_shape[0], net.outputs()])?
        .into_any())
}

/// The input rows `X` (shape, values) and the folded network y = tanh(X A + c) B + d built from
/// the arrays, with the shapes checked against each other; a network error is reported as
/// "`what`: error" (the calls that evaluate it).
#[allow(non_snake_case, clippy::type_complexity)]
fn folded_net<'a>(
    what: &str,
    X: &'a FloatArray<'_>,
    A: &FloatArray<'_>,
    c: &FloatArray<'_>,
    B: &FloatArray<'_>,
    d: &FloatArray<'_>,
) -> PyResult<([usize; 2], Cow<'a, [f64]>, surrogate::FoldedNet)> {
    let err = |e: surrogate::EvalError| PyValueError::new_err(format!("{what}: {e}"));
    let (x_shape, x) = dense::<2>(X, "X", "(n, p)")?;
    let (a_shape, a) = dense::<2>(A, "A", "(p, H)")?;
    let (_, c) = dense::<1>(c, "c", "(H,)")?;
    let (b_shape, b) = dense::<2>(B, "B", "(H, m)")?;
    let (_, d) = dense::<1>(d, "d", "(m,)")?;
    let net = surrogate::FoldedNet::new(&a, a_shape, &c, &b, b_shape, &d).map_err(err)?;
    net.check_input_shape(x_shape).map_err(err)?;
    Ok((x_shape, x, net))
}

/// The pool for `threads` (None: the global pool), run `f` in it with the GIL released.
fn in_pool<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    what: &str,
    f: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    if threads == Some(0) {
        return Err(PyValueError::new_err(format!(
            "{what}: `threads`: must be >= 1 or None (all cores)"
        )));
    }
    let pool = threads.map(eval_pool).transpose()?;
    Ok(py.detach(|| match &pool {
        Some(pool) => pool.install(f),
        None => f(),
    }))
}

/// The first problem of the input checks as `(problem, row, col, value, count)` (see
/// `check_inputs`).
type ProblemTuple = (Option<&'static str>, usize, usize, f64, usize);

fn problem_tuple(problem: &Option<surrogate::InputProblem>) -> ProblemTuple {
    match *problem {
        None => (None, 0, 0, 0.0, 0),
        Some(surrogate::InputProblem::NonFinite { row, col }) => {
            (Some("nonfinite"), row, col, 0.0, 1)
        }
        Some(surrogate::InputProblem::Negative { row, frac, value }) => {
            (Some("negative"), row, frac, value, 1)
        }
        Some(surrogate::InputProblem::Sum { row, sum, count }) => (Some("sum"), row, 0, sum, count),
    }
}

/// `precision` of the evaluator calls: "f64" or "f32" (`what` names the call in the error).
fn parse_precision(what: &str, precision: &str) -> PyResult<surrogate::Precision> {
    match precision {
        "f64" => Ok(surrogate::Precision::F64),
        "f32" => Ok(surrogate::Precision::F32),
        other => Err(PyValueError::new_err(format!(
            "{what}: `precision`: must be \"f64\" or \"f32\", got {other:?}"
        ))),
    }
}

/// The whole prediction of a sample-level model in one pass over chunks of rows (crates/surrogate
/// `Predict`): the input checks, the training-range test (`range_lo`, `range_hi`: bounds with
/// their tolerance; None: not tested), the applicability-domain flag (`domain`: a `DomainIndex`;
/// None: not tested) and the folded network y = tanh(X A + c) B + d, GIL released. Returns
/// `(problem, col_min, col_max, (out_of_range, outside_domain, outside_domain_range), y)` with
/// `problem` the tuple of `check_inputs` (when its kind is not None, the counts and y are
/// unspecified) and y (n, m) float64: the same values as the separate calls.
#[pyfunction]
#[pyo3(signature = (X, A, c, B, d, fraction_idx, tol, range_lo=None, range_hi=None, domain=None, threads=None, precision="f64"))]
#[allow(non_snake_case, clippy::too_many_arguments, clippy::type_complexity)]
pub(crate) fn checked_forward<'py>(
    py: Python<'py>,
    X: FloatArray<'py>,
    A: FloatArray<'py>,
    c: FloatArray<'py>,
    B: FloatArray<'py>,
    d: FloatArray<'py>,
    fraction_idx: Vec<usize>,
    tol: f64,
    range_lo: Option<FloatArray<'py>>,
    range_hi: Option<FloatArray<'py>>,
    domain: Option<Bound<'py, DomainIndex>>,
    threads: Option<usize>,
    precision: &str,
) -> PyResult<(
    ProblemTuple,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    (usize, usize, usize),
    Bound<'py, PyAny>,
)> {
    let err = |e: surrogate::EvalError| PyValueError::new_err(format!("checked_forward: {e}"));
    let precision = parse_precision("checked_forward", precision)?;
    let (x_shape, x, net) = folded_net("checked_forward", &X, &A, &c, &B, &d)?;
    let range = match (&range_lo, &range_hi) {
        (Some(lo), Some(hi)) => Some((
            dense::<1>(lo, "range_lo", "(p,)")?.1,
            dense::<1>(hi, "range_hi", "(p,)")?.1,
        )),
        (None, None) => None,
        _ => {
            return Err(PyValueError::new_err(
                "checked_forward: `range_lo` and `range_hi` go together (both or neither)",
            ))
        }
    };
    let index = domain.as_ref().map(|dm| &dm.get().inner);
    let pr = surrogate::Predict {
        net: &net,
        precision,
        fraction_idx: &fraction_idx,
        tol,
        range: range.as_ref().map(|(lo, hi)| (&lo[..], &hi[..])),
        domain: index,
    };
    let mut y = vec![0.0f64; x_shape[0] * net.outputs()];
    let s = in_pool(py, threads, "checked_forward", || pr.run(&x, &mut y))?.map_err(err)?;
    Ok((
        problem_tuple(&s.checks.problem),
        PyArray1::from_vec(py, s.checks.col_min),
        PyArray1::from_vec(py, s.checks.col_max),
        (s.out_of_range, s.outside_domain, s.outside_domain_range),
        PyArray1::from_vec(py, y)
            .reshape([x_shape[0], net.outputs()])?
            .into_any(),
    ))
}

/// One-pass input checks of a surrogate's rows (see crates/surrogate `check_inputs`): returns
/// `(problem, row, col, value, count, col_min, col_max)` with `problem` None, "nonfinite",
/// "negative" (`col`: position in `fraction_idx`) or "sum" (`value`: the sum, `count`: rows off).
#[pyfunction]
#[pyo3(signature = (X, fraction_idx, tol, threads=None))]
#[allow(non_snake_case, clippy::type_complexity)]
pub(crate) fn check_inputs<'py>(
    py: Python<'py>,
    X: FloatArray<'py>,
    fraction_idx: Vec<usize>,
    tol: f64,
    threads: Option<usize>,
) -> PyResult<(
    Option<&'static str>,
    usize,
    usize,
    f64,
    usize,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
)> {
    let err = |e: surrogate::EvalError| PyValueError::new_err(format!("check_inputs: {e}"));
    let (shape, x) = dense::<2>(&X, "X", "(n, p)")?;
    let summary = in_pool(py, threads, "check_inputs", || {
        surrogate::check_inputs(&x, shape[1], &fraction_idx, tol, true)
    })?
    .map_err(err)?;
    let (kind, row, col, value, count) = problem_tuple(&summary.problem);
    Ok((
        kind,
        row,
        col,
        value,
        count,
        PyArray1::from_vec(py, summary.col_min),
        PyArray1::from_vec(py, summary.col_max),
    ))
}

/// Applicability domain of a sample-level model with an exact, pruned nearest-training-row search
/// (crates/surrogate `DomainIndex`). Built once per model.
#[pyclass(frozen, module = "gravelbed._dem")]
pub(crate) struct DomainIndex {
    inner: surrogate::DomainIndex,
}

#[pymethods]
impl DomainIndex {
    /// `points`: standardised training rows (n, p); `mean`, `scale`: the standardisation; `lo`,
    /// `hi`: the range bounds (raw units); `threshold`: the distance threshold.
    #[new]
    fn new(
        points: FloatArray<'_>,
        mean: FloatArray<'_>,
        scale: FloatArray<'_>,
        lo: FloatArray<'_>,
        hi: FloatArray<'_>,
        threshold: f64,
    ) -> PyResult<Self> {
        let err = |e: surrogate::EvalError| PyValueError::new_err(format!("DomainIndex: {e}"));
        let (shape, pts) = dense::<2>(&points, "points", "(n, p)")?;
        let (_, mean) = dense::<1>(&mean, "mean", "(p,)")?;
        let (_, scale) = dense::<1>(&scale, "scale", "(p,)")?;
        let (_, lo) = dense::<1>(&lo, "lo", "(p,)")?;
        let (_, hi) = dense::<1>(&hi, "hi", "(p,)")?;
        let inner = surrogate::DomainIndex::new(&pts, shape, &mean, &scale, &lo, &hi, threshold)
            .map_err(err)?;
        Ok(DomainIndex { inner })
    }

    /// `(in_range, distance, inside, widen)` per row of raw inputs X (n, p).
    #[pyo3(signature = (X, threads=None))]
    #[allow(non_snake_case, clippy::type_complexity)]
    fn check<'py>(
        &self,
        py: Python<'py>,
        X: FloatArray<'py>,
        threads: Option<usize>,
    ) -> PyResult<(
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let x = self.rows(&X)?;
        let r = in_pool(py, threads, "DomainIndex.check", || self.inner.check(&x))?
            .map_err(|e| PyValueError::new_err(format!("DomainIndex.check: {e}")))?;
        Ok((
            PyArray1::from_vec(py, r.in_range),
            PyArray1::from_vec(py, r.distance),
            PyArray1::from_vec(py, r.inside),
            PyArray1::from_vec(py, r.widen),
        ))
    }

    /// `(in_range, inside)` per row of raw inputs X (n, p): the flags of `check` (the same values)
    /// from the flag-only search (a k-d tree; it stops at the first training row within the
    /// threshold).
    #[pyo3(signature = (X, threads=None))]
    #[allow(non_snake_case, clippy::type_complexity)]
    fn inside<'py>(
        &self,
        py: Python<'py>,
        X: FloatArray<'py>,
        threads: Option<usize>,
    ) -> PyResult<(Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<bool>>)> {
        let x = self.rows(&X)?;
        let (ir, ins) = in_pool(py, threads, "DomainIndex.inside", || self.inner.inside(&x))?
            .map_err(|e| PyValueError::new_err(format!("DomainIndex.inside: {e}")))?;
        Ok((PyArray1::from_vec(py, ir), PyArray1::from_vec(py, ins)))
    }

    /// `(distance, stats)` on one thread, stats = {rows, leaves_visited, bounds, exact}: the work
    /// the pruned search did (brute force: `points` full distances per row).
    #[allow(non_snake_case)]
    fn search_stats<'py>(
        &self,
        py: Python<'py>,
        X: FloatArray<'py>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let x = self.rows(&X)?;
        let (d, st) = py
            .detach(|| self.inner.search_stats(&x))
            .map_err(|e| PyValueError::new_err(format!("DomainIndex.search_stats: {e}")))?;
        let out = PyDict::new(py);
        out.set_item("rows", st.rows)?;
        out.set_item("leaves_visited", st.leaves_visited)?;
        out.set_item("bounds", st.bounds)?;
        out.set_item("exact", st.exact)?;
        Ok((PyArray1::from_vec(py, d), out))
    }

    /// Training rows, inputs, bound-subspace dimension and leaves of the index.
    #[getter]
    fn points(&self) -> usize {
        self.inner.points()
    }
    #[getter]
    fn inputs(&self) -> usize {
        self.inner.inputs()
    }
    #[getter]
    fn dims(&self) -> usize {
        self.inner.dims()
    }
    #[getter]
    fn leaves(&self) -> usize {
        self.inner.leaves()
    }
}

impl DomainIndex {
    /// The rows of `X` as a row-major slice, after checking that it is 2-D with one column per
    /// input of the index.
    #[allow(non_snake_case)]
    fn rows<'a>(&self, X: &'a FloatArray<'_>) -> PyResult<Cow<'a, [f64]>> {
        let (shape, x) = dense::<2>(X, "X", "(n, p)")?;
        if shape[1] != self.inner.inputs() {
            return Err(PyValueError::new_err(format!(
                "DomainIndex: `X`: expected shape (n, {}), got ({}, {})",
                self.inner.inputs(),
                shape[0],
                shape[1]
            )));
        }
        Ok(x)
    }
}

/// Instruction set `folded_forward` runs with on this CPU: "avx512", "avx2" or "portable".
#[pyfunction]
pub(crate) fn folded_forward_kernel() -> &'static str {
    match surrogate::Kernel::best() {
        surrogate::Kernel::Avx512 => "avx512",
        surrogate::Kernel::Avx2 => "avx2",
        surrogate::Kernel::Portable => "portable",
    }
}
