//! Thin PyO3 binding of the gravelbed DEM engine and of the surrogate evaluator
//! (crates/surrogate): type conversions and error mapping only.
use gravelbed_dem as dem;
use gravelbed_surrogate as surrogate;
use numpy::{
    AllowTypeChange, PyArray1, PyArrayLike1, PyArrayLike2, PyArrayLikeDyn, PyArrayMethods,
    PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::borrow::Cow;
use std::sync::{Arc, Mutex, OnceLock};

create_exception!(
    gravelbed._dem,
    EngineError,
    PyRuntimeError,
    "Base class of engine failures (checkpoint errors and blow-ups)."
);
create_exception!(
    gravelbed._dem,
    BlowUpError,
    EngineError,
    "The simulation became unphysical; the message names the particle id, the step and the likely cause."
);
create_exception!(
    gravelbed._dem,
    ConfigError,
    PyValueError,
    "Invalid configuration or input (field and allowed range in the message), or a time step above the safe limit."
);

fn to_py(e: dem::DemError) -> PyErr {
    let msg = e.to_string();
    match e {
        dem::DemError::InvalidConfig { .. } | dem::DemError::TimeStepTooLarge { .. } => {
            ConfigError::new_err(msg)
        }
        dem::DemError::BlowUp { .. } => BlowUpError::new_err(msg),
        dem::DemError::Checkpoint(_) => EngineError::new_err(msg),
    }
}

fn make_pool(threads: Option<usize>) -> PyResult<Arc<rayon::ThreadPool>> {
    if threads == Some(0) {
        return Err(ConfigError::new_err(
            "invalid configuration: `threads`: must be >= 1 or None (all cores)",
        ));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map(Arc::new)
        .map_err(|e| EngineError::new_err(format!("could not start the thread pool: {e}")))
}

fn rows3(
    a: &PyArrayLike2<'_, f64, AllowTypeChange>,
    name: &str,
    n: Option<usize>,
) -> PyResult<Vec<[f64; 3]>> {
    let v = a.as_array();
    let shape = v.shape();
    if shape[1] != 3 || n.is_some_and(|n| shape[0] != n) {
        return Err(ConfigError::new_err(format!(
            "invalid configuration: `{name}`: expected shape ({}, 3), got {shape:?}",
            n.map_or("n".to_string(), |n| n.to_string())
        )));
    }
    Ok(v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

fn materials_u32(a: &PyArrayLike1<'_, i64, AllowTypeChange>) -> PyResult<Vec<u32>> {
    a.as_array()
        .iter()
        .enumerate()
        .map(|(k, &m)| {
            u32::try_from(m).map_err(|_| {
                ConfigError::new_err(format!(
                    "invalid configuration: `materials[{k}]`: material index must be >= 0, got {m}"
                ))
            })
        })
        .collect()
}

fn vec3_py<'py>(py: Python<'py>, v: &[[f64; 3]]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = v.iter().flat_map(|a| a.iter().copied()).collect();
    Ok(PyArray1::from_vec(py, flat)
        .reshape([v.len(), 3])?
        .into_any())
}

/// A DEM simulation (see the `gravelbed._dem` stub for the API).
#[pyclass(module = "gravelbed._dem")]
struct Simulation {
    sim: dem::Simulation,
    pool: Arc<rayon::ThreadPool>,
}

#[pymethods]
impl Simulation {
    #[new]
    #[pyo3(signature = (config_json, threads=None))]
    fn new(config_json: &str, threads: Option<usize>) -> PyResult<Self> {
        let cfg: dem::SimConfig = serde_json::from_str(config_json)
            .map_err(|e| ConfigError::new_err(format!("invalid configuration JSON: {e}")))?;
        let sim = dem::Simulation::new(cfg).map_err(to_py)?;
        Ok(Simulation {
            sim,
            pool: make_pool(threads)?,
        })
    }

    #[pyo3(signature = (positions, radii, materials, velocities=None))]
    fn add_particles(
        &mut self,
        positions: PyArrayLike2<'_, f64, AllowTypeChange>,
        radii: PyArrayLike1<'_, f64, AllowTypeChange>,
        materials: PyArrayLike1<'_, i64, AllowTypeChange>,
        velocities: Option<PyArrayLike2<'_, f64, AllowTypeChange>>,
    ) -> PyResult<()> {
        let r: Vec<f64> = radii.as_array().iter().copied().collect();
        let pos = rows3(&positions, "positions", Some(r.len()))?;
        let vel = velocities
            .as_ref()
            .map(|v| rows3(v, "velocities", Some(r.len())))
            .transpose()?;
        let m = materials_u32(&materials)?;
        self.sim
            .add_particles(&pos, &r, &m, vel.as_deref())
            .map_err(to_py)
    }

    #[pyo3(signature = (radii, materials, region_json, max_attempts=2000, velocity=(0.0, 0.0, 0.0), all_or_nothing=false))]
    #[allow(clippy::too_many_arguments)]
    fn insert_random(
        &mut self,
        py: Python<'_>,
        radii: PyArrayLike1<'_, f64, AllowTypeChange>,
        materials: PyArrayLike1<'_, i64, AllowTypeChange>,
        region_json: &str,
        max_attempts: u32,
        velocity: (f64, f64, f64),
        all_or_nothing: bool,
    ) -> PyResult<usize> {
        let region: dem::Region = serde_json::from_str(region_json)
            .map_err(|e| ConfigError::new_err(format!("invalid region JSON: {e}")))?;
        let r: Vec<f64> = radii.as_array().iter().copied().collect();
        let m = materials_u32(&materials)?;
        let sim = &mut self.sim;
        let v = [velocity.0, velocity.1, velocity.2];
        py.detach(|| {
            if all_or_nothing {
                sim.insert_random_all(&r, &m, &region, max_attempts, v)
            } else {
                sim.insert_random(&r, &m, &region, max_attempts, v)
            }
        })
        .map_err(to_py)
    }

    /// Run `steps` steps without the GIL, in this simulation's own thread pool.
    fn run(&mut self, py: Python<'_>, steps: u64) -> PyResult<()> {
        let pool = self.pool.clone();
        let sim = &mut self.sim;
        py.detach(|| pool.install(|| sim.run(steps))).map_err(to_py)
    }

    fn set_vibration(
        &mut self,
        axis: (f64, f64, f64),
        amplitude: f64,
        period: f64,
    ) -> PyResult<()> {
        let v = dem::Vibration {
            axis: [axis.0, axis.1, axis.2],
            amplitude,
            period,
        };
        self.sim.try_set_vibration(Some(v)).map_err(to_py)
    }

    fn clear_vibration(&mut self) {
        self.sim.set_vibration(None);
    }

    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }
    #[getter]
    fn step(&self) -> u64 {
        self.sim.step()
    }
    #[getter]
    fn dt(&self) -> f64 {
        self.sim.dt()
    }
    #[getter]
    fn n_particles(&self) -> usize {
        self.sim.len()
    }
    #[getter]
    fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }
    #[getter]
    fn config_json(&self) -> PyResult<String> {
        serde_json::to_string(self.sim.config()).map_err(|e| EngineError::new_err(e.to_string()))
    }

    fn __len__(&self) -> usize {
        self.sim.len()
    }

    fn kinetic_energy(&self) -> f64 {
        self.sim.kinetic_energy()
    }

    /// Particle arrays in ascending id order (= insertion order).
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.sim.particles();
        let order = p.id_order();
        let pick = |v: &[f64]| -> Vec<f64> { order.iter().map(|&i| v[i]).collect() };
        let pick3 = |v: &[[f64; 3]]| -> Vec<[f64; 3]> { order.iter().map(|&i| v[i]).collect() };
        let d = PyDict::new(py);
        d.set_item(
            "id",
            PyArray1::from_vec(py, order.iter().map(|&i| p.id[i]).collect()),
        )?;
        d.set_item(
            "material",
            PyArray1::from_vec(py, order.iter().map(|&i| p.material[i]).collect()),
        )?;
        d.set_item("position", vec3_py(py, &pick3(&p.x))?)?;
        d.set_item("velocity", vec3_py(py, &pick3(&p.v))?)?;
        d.set_item("angular_velocity", vec3_py(py, &pick3(&p.omega))?)?;
        d.set_item("radius", PyArray1::from_vec(py, pick(&p.radius)))?;
        d.set_item("mass", PyArray1::from_vec(py, pick(&p.mass)))?;
        Ok(d)
    }

    fn wall_offset(&self) -> (f64, f64, f64) {
        let o = self.sim.wall_offset();
        (o[0], o[1], o[2])
    }

    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.sim.stats();
        let d = PyDict::new(py);
        d.set_item("n_particles", s.n_particles)?;
        d.set_item("n_pairs", s.n_pairs)?;
        d.set_item("n_contacts", s.n_contacts)?;
        d.set_item("n_wall_contacts", s.n_wall_contacts)?;
        d.set_item("neighbor_builds", s.neighbor_builds)?;
        d.set_item("max_overlap_ratio", s.max_overlap_ratio)?;
        d.set_item("skin", s.skin)?;
        d.set_item("step", s.step)?;
        d.set_item("time", s.time)?;
        d.set_item("threads", self.pool.current_num_threads())?;
        let secs = PyDict::new(py);
        for (k, v) in s.seconds.named() {
            secs.set_item(k, v)?;
        }
        d.set_item("seconds", secs)?;
        Ok(d)
    }

    fn checkpoint<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.sim.checkpoint())
    }

    #[staticmethod]
    #[pyo3(signature = (data, threads=None))]
    fn restore(data: &[u8], threads: Option<usize>) -> PyResult<Self> {
        let sim = dem::Simulation::restore(data).map_err(to_py)?;
        Ok(Simulation {
            sim,
            pool: make_pool(threads)?,
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Simulation(n_particles={}, step={}, time={:.6e}, dt={:.3e}, threads={})",
            self.sim.len(),
            self.sim.step(),
            self.sim.time(),
            self.sim.dt(),
            self.pool.current_num_threads()
        )
    }
}

/// Rayleigh time T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766), G = E / (2 (1 + nu)), s.
#[pyfunction]
fn rayleigh_time(radius: f64, density: f64, youngs_modulus: f64, poisson_ratio: f64) -> f64 {
    dem::rayleigh_time(radius, density, youngs_modulus, poisson_ratio)
}

/// Largest time step the engine accepts for a particle: 0.2 x its Rayleigh time, s.
#[pyfunction]
fn max_time_step(radius: f64, density: f64, youngs_modulus: f64, poisson_ratio: f64) -> f64 {
    dem::max_time_step(radius, density, youngs_modulus, poisson_ratio)
}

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
#[pyfunction]
#[pyo3(signature = (X, A, c, B, d, threads=None))]
#[allow(non_snake_case)]
fn folded_forward<'py>(
    py: Python<'py>,
    X: FloatArray<'py>,
    A: FloatArray<'py>,
    c: FloatArray<'py>,
    B: FloatArray<'py>,
    d: FloatArray<'py>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let err = |e: surrogate::EvalError| PyValueError::new_err(format!("folded_forward: {e}"));
    if threads == Some(0) {
        return Err(PyValueError::new_err(
            "folded_forward: `threads`: must be >= 1 or None (all cores)",
        ));
    }
    let (x_shape, x) = dense::<2>(&X, "X", "(n, p)")?;
    let (a_shape, a) = dense::<2>(&A, "A", "(p, H)")?;
    let (_, c) = dense::<1>(&c, "c", "(H,)")?;
    let (b_shape, b) = dense::<2>(&B, "B", "(H, m)")?;
    let (_, d) = dense::<1>(&d, "d", "(m,)")?;
    let net = surrogate::FoldedNet::new(&a, a_shape, &c, &b, b_shape, &d).map_err(err)?;
    net.check_input_shape(x_shape).map_err(err)?;
    let pool = threads.map(eval_pool).transpose()?;
    let mut y = vec![0.0f64; x_shape[0] * net.outputs()];
    py.detach(|| match &pool {
        Some(pool) => pool.install(|| net.forward(&x, &mut y)),
        None => net.forward(&x, &mut y),
    })
    .map_err(err)?;
    Ok(PyArray1::from_vec(py, y)
        .reshape([x_shape[0], net.outputs()])?
        .into_any())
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

/// One-pass input checks of a surrogate's rows (see crates/surrogate `check_inputs`): returns
/// `(problem, row, col, value, count, col_min, col_max)` with `problem` None, "nonfinite",
/// "negative" (`col`: position in `fraction_idx`) or "sum" (`value`: the sum, `count`: rows off).
#[pyfunction]
#[pyo3(signature = (X, fraction_idx, tol, threads=None))]
#[allow(non_snake_case, clippy::type_complexity)]
fn check_inputs<'py>(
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
    let (kind, row, col, value, count) = match summary.problem {
        None => (None, 0, 0, 0.0, 0),
        Some(surrogate::InputProblem::NonFinite { row, col }) => {
            (Some("nonfinite"), row, col, 0.0, 1)
        }
        Some(surrogate::InputProblem::Negative { row, frac, value }) => {
            (Some("negative"), row, frac, value, 1)
        }
        Some(surrogate::InputProblem::Sum { row, sum, count }) => (Some("sum"), row, 0, sum, count),
    };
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
struct DomainIndex {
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
        let (shape, x) = self.rows(&X)?;
        let _ = shape;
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
    /// from the flag-only search, which stops at the first training row within the threshold.
    #[pyo3(signature = (X, threads=None))]
    #[allow(non_snake_case, clippy::type_complexity)]
    fn inside<'py>(
        &self,
        py: Python<'py>,
        X: FloatArray<'py>,
        threads: Option<usize>,
    ) -> PyResult<(Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<bool>>)> {
        let (_, x) = self.rows(&X)?;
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
        let (_, x) = self.rows(&X)?;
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
    #[allow(non_snake_case)]
    fn rows<'a>(&self, X: &'a FloatArray<'_>) -> PyResult<([usize; 2], Cow<'a, [f64]>)> {
        let (shape, x) = dense::<2>(X, "X", "(n, p)")?;
        if shape[1] != self.inner.inputs() {
            return Err(PyValueError::new_err(format!(
                "DomainIndex: `X`: expected shape (n, {}), got ({}, {})",
                self.inner.inputs(),
                shape[0],
                shape[1]
            )));
        }
        Ok((shape, x))
    }
}

/// Instruction set `folded_forward` runs with on this CPU: "avx512", "avx2" or "portable".
#[pyfunction]
fn folded_forward_kernel() -> &'static str {
    match surrogate::Kernel::best() {
        surrogate::Kernel::Avx512 => "avx512",
        surrogate::Kernel::Avx2 => "avx2",
        surrogate::Kernel::Portable => "portable",
    }
}

#[pymodule]
fn _dem(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ENGINE_VERSION", dem::VERSION)?;
    m.add("EngineError", py.get_type::<EngineError>())?;
    m.add("BlowUpError", py.get_type::<BlowUpError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add_class::<Simulation>()?;
    m.add_function(wrap_pyfunction!(rayleigh_time, m)?)?;
    m.add_function(wrap_pyfunction!(max_time_step, m)?)?;
    m.add_function(wrap_pyfunction!(folded_forward, m)?)?;
    m.add_function(wrap_pyfunction!(folded_forward_kernel, m)?)?;
    m.add_function(wrap_pyfunction!(check_inputs, m)?)?;
    m.add_class::<DomainIndex>()?;
    Ok(())
}
