//! `gravelbed._dem.Simulation` (the engine's `Simulation` in its own thread pool, the GIL released
//! while it steps) and the time-step helpers `rayleigh_time`, `max_time_step`.
use crate::{to_py, ConfigError, EngineError};
use gravelbed_dem as dem;
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1, PyArrayLike2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::sync::Arc;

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
pub(crate) struct Simulation {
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
pub(crate) fn rayleigh_time(
    radius: f64,
    density: f64,
    youngs_modulus: f64,
    poisson_ratio: f64,
) -> f64 {
    dem::rayleigh_time(radius, density, youngs_modulus, poisson_ratio)
}

/// Largest time step the engine accepts for a particle: 0.2 x its Rayleigh time, s.
#[pyfunction]
pub(crate) fn max_time_step(
    radius: f64,
    density: f64,
    youngs_modulus: f64,
    poisson_ratio: f64,
) -> f64 {
    dem::max_time_step(radius, density, youngs_modulus, poisson_ratio)
}
