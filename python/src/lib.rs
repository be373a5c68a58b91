//! `stereoservo._stereoservo`: the Rust library seen from Python, as thin
//! as it can be. Everything runs in the library with the GIL released;
//! this layer converts arguments and results and maps the library's input
//! errors (exit code 2 on the command line) to `ValueError` with the same
//! message, everything else to `RuntimeError`.

use std::path::PathBuf;

use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::IntoPyObjectExt;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use stereoservo::job::{MeasureKind, Plugins, RunJob, run_job_with};
use stereoservo::model::control::Law;
use stereoservo::scenario::Override;
use stereoservo::sweep::{Axis, MetricKind, MetricStats, SIGNAL_COLUMN, SweepRow, SweepSpec, WALL_COLUMN, run_sweep};

/// The library's error as the matching Python exception.
fn to_py(e: stereoservo::Error) -> PyErr {
    if e.exit_code() == 2 {
        PyValueError::new_err(e.to_string())
    } else {
        PyRuntimeError::new_err(e.to_string())
    }
}

/// `measure=`, as `--measure` takes it (`MeasureKind`'s names).
fn measure_kind(name: &str) -> PyResult<MeasureKind> {
    name.parse().map_err(PyValueError::new_err)
}

/// Refuses a `measure=` that is none (a `ValueError` naming those there
/// are), for the Python code that takes one before it runs anything.
#[pyfunction]
fn check_measure(measure: &str) -> PyResult<()> {
    measure_kind(measure).map(|_| ())
}

/// The gains a tuning of `law` searches, declared beside the gains
/// (`Law::search_space`): (`--set` key, low, high), each drawn
/// log-uniformly. An unknown law is a `ValueError` naming the laws.
#[pyfunction]
fn search_space(law: &str) -> PyResult<Vec<(&'static str, f64, f64)>> {
    let law: Law = law.parse().map_err(PyValueError::new_err)?;
    Ok(law.search_space().iter().map(|g| (g.key, g.low, g.high)).collect())
}

/// A validated scenario (immutable: `with_set` gives a new one).
#[pyclass(frozen, name = "Scenario", module = "stereoservo")]
#[derive(Clone)]
struct PyScenario {
    inner: stereoservo::Scenario,
}

/// A Python value as the TOML literal `--set` takes, or why it has none.
fn toml_literal(key: &str, v: &Bound<'_, PyAny>) -> PyResult<String> {
    if v.is_instance_of::<PyBool>() {
        return Ok(if v.extract::<bool>()? { "true" } else { "false" }.into());
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(v.extract::<i64>()?.to_string());
    }
    if v.is_instance_of::<PyFloat>() {
        let x: f64 = v.extract()?;
        return Ok(if x.is_nan() {
            "nan".into()
        } else if x.is_infinite() {
            if x > 0.0 { "inf".into() } else { "-inf".into() }
        } else {
            format!("{x:?}")
        });
    }
    if v.is_instance_of::<PyString>() {
        // A JSON string's escapes are all TOML basic-string escapes.
        let s: String = v.extract()?;
        return Ok(serde_json::Value::from(s).to_string());
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<String> = v
            .try_iter()?
            .map(|item| toml_literal(key, &item?))
            .collect::<PyResult<_>>()?;
        return Ok(format!("[{}]", items.join(", ")));
    }
    Err(PyValueError::new_err(format!(
        "--set {key}: a {} has no TOML value (use a bool, int, float, str or list)",
        v.get_type().name()?
    )))
}

#[pymethods]
impl PyScenario {
    /// A built-in scenario by name (`"paper"`, `"large"`, `"wide_lens"`)
    /// or a scenario file.
    #[staticmethod]
    fn load(spec: &str) -> PyResult<Self> {
        stereoservo::Scenario::load(spec)
            .map(|inner| Self { inner })
            .map_err(to_py)
    }

    /// A scenario from TOML text (`name` is what messages call it).
    #[staticmethod]
    #[pyo3(signature = (text, name = "<python>"))]
    fn from_toml(text: &str, name: &str) -> PyResult<Self> {
        stereoservo::Scenario::from_toml(text, name)
            .map(|inner| Self { inner })
            .map_err(to_py)
    }

    /// The scenario with dotted keys set, as `--set KEY=VALUE` does (the
    /// same keys, values and checks; a bad one raises `ValueError`).
    fn with_set(&self, sets: &Bound<'_, PyDict>) -> PyResult<Self> {
        let args = sets
            .iter()
            .map(|(k, v)| {
                let key: String = k.extract()?;
                Ok(format!("{key}={}", toml_literal(&key, &v)?))
            })
            .collect::<PyResult<Vec<_>>>()?;
        self.with_set_args(args)
    }

    /// The scenario with `--set KEY=VALUE` arguments applied, as the
    /// command line takes them (the value's text a TOML literal, a bare
    /// word a string; a bad one raises `ValueError` with the command
    /// line's message).
    fn with_set_args(&self, args: Vec<String>) -> PyResult<Self> {
        let overrides = args
            .iter()
            .map(|a| Override::parse_set(a).map_err(to_py))
            .collect::<PyResult<Vec<_>>>()?;
        self.inner
            .with_overrides(&overrides)
            .map(|inner| Self { inner })
            .map_err(to_py)
    }

    /// The values in this scenario of the gains a tuning of `law`
    /// searches (`search_space(law)`'s keys → value).
    fn gains(&self, law: &str) -> PyResult<Vec<(&'static str, f64)>> {
        let law: Law = law.parse().map_err(PyValueError::new_err)?;
        let params = self.inner.controller();
        Ok(law.search_space().iter().map(|g| (g.key, (g.value)(params))).collect())
    }

    /// The TOML text of the scenario (with every `with_set` applied).
    fn to_toml(&self) -> &str {
        self.inner.to_toml()
    }

    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }

    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed()
    }

    /// The followers' ids, in the paper's order.
    #[getter]
    fn followers(&self) -> Vec<String> {
        self.inner.followers().iter().map(|f| f.id.clone()).collect()
    }

    /// `plant.torque_limit`, N·m (`None`: unlimited).
    #[getter]
    fn torque_limit(&self) -> Option<f64> {
        self.inner.plant().torque_limit
    }

    /// `[metrics] window` resolved against the duration: (t0, t1), s.
    #[getter]
    fn metrics_window(&self) -> (f64, f64) {
        let [t0, t1] = self.inner.metrics_window();
        (t0, t1)
    }

    /// The leaders' ids.
    #[getter]
    fn leaders(&self) -> Vec<String> {
        self.inner.leaders().iter().map(|l| l.id.clone()).collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}: {} followers, {} leaders, {} s)",
            self.inner.name(),
            self.inner.followers().len(),
            self.inner.leaders().len(),
            self.inner.duration()
        )
    }
}

/// What a Python controller is handed at every control step: what the
/// library's `Controller` trait receives, as numpy arrays and floats, and
/// the servo reference (11)–(12) the built-in laws share, so that a law of
/// one's own can start from it.
#[pyclass(frozen, get_all, name = "Observation", module = "stereoservo")]
struct PyObservation {
    /// Simulated time and control period, s.
    t: f64,
    dt: f64,
    /// The follower's id.
    follower: String,
    /// Joint angles (rad) and rates (rad/s) from the encoders.
    q: Py<PyAny>,
    qdot: Py<PyAny>,
    /// m (the target point's features, px), e = m_d − m, J_i (3 × 2,
    /// px/rad), J_o (3 × 3, px/m), V_o (m/s): `None` while the follower sees
    /// none of its neighbours.
    m: Py<PyAny>,
    e: Py<PyAny>,
    robot_jacobian: Py<PyAny>,
    object_jacobian: Py<PyAny>,
    target_velocity: Py<PyAny>,
    /// m_d, px.
    m_d: Py<PyAny>,
    /// M̂(q), Ĉ(q, q̇) (2 × 2) and Ĝ(q) of the nominal model.
    #[pyo3(name = "M")]
    mass: Py<PyAny>,
    #[pyo3(name = "C")]
    coriolis: Py<PyAny>,
    #[pyo3(name = "G")]
    gravity: Py<PyAny>,
    /// Whether a camera frame arrived at this step.
    new_frame: bool,
    /// q̇_r, q̈_r and s = q̇ − q̇_r of the paper's servo reference.
    qdot_r: Py<PyAny>,
    qddot_r: Py<PyAny>,
    s: Py<PyAny>,
}

#[pymethods]
impl PyObservation {
    fn __repr__(&self) -> String {
        format!("Observation({} at t = {:.4} s)", self.follower, self.t)
    }
}

/// A follower's law written in Python: the callable gets an
/// `Observation` every control step and returns τ (two floats, N·m).
struct PyController {
    callable: Py<PyAny>,
    follower: String,
    reference: stereoservo::model::control::ServoReference,
    /// The scenario law's diagnostic names, logged as NaN (timeseries.csv
    /// keeps its columns).
    diagnostic_names: Vec<String>,
    /// The first failure, raised once the run is over.
    failure: std::sync::Arc<std::sync::Mutex<Option<PyErr>>>,
}

impl PyController {
    fn observe<'py>(&mut self, py: Python<'py>, obs: &stereoservo::control::Observation) -> PyResult<PyObservation> {
        let v2 = |v: &nalgebra::Vector2<f64>| v.as_slice().to_vec().into_pyarray(py).into_any().unbind();
        let v3 = |v: &nalgebra::Vector3<f64>| v.as_slice().to_vec().into_pyarray(py).into_any().unbind();
        let matrix = |rows: usize, cols: usize, at: &dyn Fn(usize, usize) -> f64| -> PyResult<Py<PyAny>> {
            let data: Vec<f64> = (0..rows).flat_map(|r| (0..cols).map(move |c| at(r, c))).collect();
            Ok(data.into_pyarray(py).reshape([rows, cols])?.into_any().unbind())
        };
        let r = self.reference.step(&obs.q, &obs.qdot, &obs.m_d, obs.target, obs.dt);
        let none = || py.None();
        let (m, e, jr, jo, vo) = match obs.target {
            Some(t) => (
                v3(&t.m),
                v3(&(obs.m_d - t.m)),
                matrix(3, 2, &|r, c| t.robot_jacobian[(r, c)])?,
                matrix(3, 3, &|r, c| t.object_jacobian[(r, c)])?,
                v3(&t.target_velocity),
            ),
            None => (none(), none(), none(), none(), none()),
        };
        let (mm, cc) = (obs.model.mass_matrix(&obs.q), obs.model.coriolis(&obs.q, &obs.qdot));
        Ok(PyObservation {
            t: obs.t,
            dt: obs.dt,
            follower: self.follower.clone(),
            q: v2(&obs.q),
            qdot: v2(&obs.qdot),
            m,
            e,
            robot_jacobian: jr,
            object_jacobian: jo,
            target_velocity: vo,
            m_d: v3(&obs.m_d),
            mass: matrix(2, 2, &|r, c| mm[(r, c)])?,
            coriolis: matrix(2, 2, &|r, c| cc[(r, c)])?,
            gravity: v2(&obs.model.gravity(&obs.q)),
            new_frame: obs.new_frame,
            qdot_r: v2(&r.qdot_r),
            qddot_r: v2(&r.qddot_r),
            s: v2(&r.s),
        })
    }

    /// τ from the callable, or the error that stops the run.
    fn torque(&mut self, obs: &stereoservo::control::Observation) -> PyResult<nalgebra::Vector2<f64>> {
        Python::attach(|py| {
            let observation = Py::new(py, self.observe(py, obs)?)?;
            let at = format!("{} at t = {:.4} s", self.follower, obs.t);
            let returned = self.callable.call1(py, (observation,)).map_err(|e| {
                let wrapped = PyRuntimeError::new_err(format!("{at}: the controller raised {e}"));
                wrapped.set_cause(py, Some(e));
                wrapped
            })?;
            let tau: Vec<f64> = returned.extract(py).map_err(|_| {
                PyValueError::new_err(format!(
                    "{at}: the controller returned {}, not a sequence of 2 floats (τ, N·m)",
                    returned.bind(py).repr().map_or("?".into(), |r| r.to_string())
                ))
            })?;
            if tau.len() != 2 || tau.iter().any(|v| !v.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "{at}: the controller returned τ = {tau:?}: expected 2 finite values (N·m)"
                )));
            }
            Ok(nalgebra::Vector2::new(tau[0], tau[1]))
        })
    }
}

impl stereoservo::control::Controller for PyController {
    fn law(&self) -> &str {
        "python"
    }

    fn diagnostic_names(&self) -> Vec<String> {
        self.diagnostic_names.clone()
    }

    fn diagnostics(&self) -> Vec<f64> {
        vec![f64::NAN; self.diagnostic_names.len()]
    }

    fn step(&mut self, obs: &stereoservo::control::Observation) -> stereoservo::control::Command {
        let failed = self.failure.lock().map_or(true, |f| f.is_some());
        let tau = if failed {
            None
        } else {
            match self.torque(obs) {
                Ok(tau) => Some(tau),
                Err(e) => {
                    if let Ok(mut slot) = self.failure.lock() {
                        slot.get_or_insert(e);
                    }
                    None
                }
            }
        };
        // A NaN torque stops the run (the loop's own check); the Python
        // error is raised after it.
        stereoservo::control::Command::torque(tau.unwrap_or(nalgebra::Vector2::new(f64::NAN, f64::NAN)))
    }
}

/// The followers' Python laws: `controller` is one callable for every
/// follower or a dict follower id → callable.
fn python_laws(
    scenario: &stereoservo::Scenario,
    controller: &Bound<'_, PyAny>,
    failure: &std::sync::Arc<std::sync::Mutex<Option<PyErr>>>,
) -> PyResult<Vec<(usize, Box<dyn stereoservo::control::Controller>)>> {
    let chosen = per_follower(scenario, controller, "controller")?;
    let p = scenario.controller();
    Ok(chosen
        .into_iter()
        .map(|(index, callable)| {
            let f = &scenario.followers()[index];
            let law: Box<dyn stereoservo::control::Controller> = Box::new(PyController {
                callable,
                follower: f.id.clone(),
                reference: stereoservo::model::control::ServoReference::new(p.lambda, p.damping, p.accel_filter_s),
                diagnostic_names: f.law.diagnostic_names().iter().map(|n| n.to_string()).collect(),
                failure: failure.clone(),
            });
            (index, law)
        })
        .collect())
}

/// What a Python estimator is handed at every camera frame for one
/// neighbour: the time now, and the frame's measurement if the neighbour
/// was measured in it.
#[pyclass(name = "EstimatorInput", frozen, get_all)]
struct PyEstimatorInput {
    follower: String,
    neighbour: String,
    /// Simulated time now, s: the estimate is asked for then.
    t: f64,
    /// Whether this frame measured the neighbour (else the fields below
    /// are `None`).
    measured: bool,
    /// When the frame was taken, s (earlier than `t` with latency).
    capture_t: Option<f64>,
    /// The marker centre triangulated, in the world frame, m (3,).
    position: Py<PyAny>,
    /// Its covariance, m² (3, 3); None also where no finite one exists
    /// (zero disparity).
    covariance: Py<PyAny>,
    /// The stereo features (x1, x2, y), px (3,).
    observation: Py<PyAny>,
}

#[pymethods]
impl PyEstimatorInput {
    fn __repr__(&self) -> String {
        format!(
            "EstimatorInput({} of {} at t = {:.4} s, {})",
            self.neighbour,
            self.follower,
            self.t,
            if self.measured { "measured" } else { "not measured" }
        )
    }
}

/// A follower's estimator of one neighbour written in Python: the
/// callable gets an `EstimatorInput` every camera frame and returns the
/// neighbour's (position, velocity) in the world now (two sequences of 3
/// floats, m and m/s), or None for no estimate.
struct PyEstimator {
    callable: Py<PyAny>,
    follower: String,
    neighbour: String,
    /// This frame's measurement, if any.
    fresh: Option<stereoservo::estimate::Fix>,
    /// The first failure, raised once the run is over.
    failure: std::sync::Arc<std::sync::Mutex<Option<PyErr>>>,
}

impl PyEstimator {
    fn call(&self, t: f64) -> PyResult<Option<(nalgebra::Vector3<f64>, nalgebra::Vector3<f64>)>> {
        Python::attach(|py| {
            let v3 = |v: &[f64]| v.to_vec().into_pyarray(py).into_any().unbind();
            let f = self.fresh.as_ref();
            let input = PyEstimatorInput {
                follower: self.follower.clone(),
                neighbour: self.neighbour.clone(),
                t,
                measured: f.is_some(),
                capture_t: f.map(|f| f.t),
                position: f.map_or_else(|| py.None(), |f| v3(f.position.as_slice())),
                covariance: match f.and_then(|f| f.covariance()) {
                    Some(c) => {
                        let rows: Vec<f64> = (0..3).flat_map(|r| (0..3).map(move |k| c[(r, k)])).collect();
                        rows.into_pyarray(py).reshape([3, 3])?.into_any().unbind()
                    }
                    None => py.None(),
                },
                observation: f.map_or_else(
                    || py.None(),
                    |f| v3(&[f.observation.x1, f.observation.x2, f.observation.y]),
                ),
            };
            let at = format!("{}'s estimator of {} at t = {t:.4} s", self.follower, self.neighbour);
            let returned = self.callable.call1(py, (Py::new(py, input)?,)).map_err(|e| {
                let wrapped = PyRuntimeError::new_err(format!("{at}: the estimator raised {e}"));
                wrapped.set_cause(py, Some(e));
                wrapped
            })?;
            if returned.is_none(py) {
                return Ok(None);
            }
            let wrong = || {
                PyValueError::new_err(format!(
                    "{at}: the estimator returned {}: expected (position, velocity), two sequences of 3 finite floats \
                     (world frame, m and m/s), or None",
                    returned.bind(py).repr().map_or("?".into(), |r| r.to_string())
                ))
            };
            let (p, v): (Vec<f64>, Vec<f64>) = returned.extract(py).map_err(|_| wrong())?;
            if p.len() != 3 || v.len() != 3 || p.iter().chain(&v).any(|x| !x.is_finite()) {
                return Err(wrong());
            }
            Ok(Some((nalgebra::Vector3::from_vec(p), nalgebra::Vector3::from_vec(v))))
        })
    }
}

impl stereoservo::estimate::Estimator for PyEstimator {
    fn name(&self) -> &str {
        "python"
    }

    fn measured(&mut self, fix: &stereoservo::estimate::Fix, _truth: Option<&stereoservo::estimate::Truth>) {
        self.fresh = Some(*fix);
    }

    fn missed(&mut self, _t: f64) {
        self.fresh = None;
    }

    fn estimate(
        &mut self,
        t: f64,
        pose: &stereoservo::model::kinematics::CameraPose,
    ) -> Option<stereoservo::estimate::Estimate> {
        let failed = self.failure.lock().map_or(true, |f| f.is_some());
        let result = if failed { Ok(None) } else { self.call(t) };
        self.fresh = None;
        let (position, velocity) = match result {
            Ok(Some(pv)) => pv,
            Ok(None) if !failed => return None,
            Ok(None) => (nalgebra::Vector3::repeat(f64::NAN), nalgebra::Vector3::repeat(f64::NAN)),
            Err(e) => {
                if let Ok(mut slot) = self.failure.lock() {
                    slot.get_or_insert(e);
                }
                // A NaN target stops the run (the law's torque goes
                // non-finite); the Python error is raised after it.
                (nalgebra::Vector3::repeat(f64::NAN), nalgebra::Vector3::repeat(f64::NAN))
            }
        };
        Some(stereoservo::estimate::Estimate::in_frame(
            pose, position, velocity, None,
        ))
    }
}

/// The followers' Python estimators: `estimator` is one callable for every
/// follower or a dict follower id → callable (each called for every
/// neighbour of that follower).
fn python_estimators(
    scenario: &stereoservo::Scenario,
    estimator: &Bound<'_, PyAny>,
    failure: &std::sync::Arc<std::sync::Mutex<Option<PyErr>>>,
) -> PyResult<Vec<(usize, stereoservo::job::EstimatorFactory)>> {
    let chosen = per_follower(scenario, estimator, "estimator")?;
    Ok(chosen
        .into_iter()
        .map(|(index, callable)| {
            let follower = scenario.followers()[index].id.clone();
            let ids: Vec<String> = (0..scenario.robot_count())
                .map(|r| scenario.robot_id(r).to_string())
                .collect();
            let failure = failure.clone();
            let make: stereoservo::job::EstimatorFactory = Box::new(move |neighbour: usize| {
                Box::new(PyEstimator {
                    callable: Python::attach(|py| callable.clone_ref(py)),
                    follower: follower.clone(),
                    neighbour: ids[neighbour].clone(),
                    fresh: None,
                    failure: failure.clone(),
                }) as Box<dyn stereoservo::estimate::Estimator>
            });
            (index, make)
        })
        .collect())
}

/// `what` (a callable, or a dict follower id → callable) as (follower
/// index, callable) pairs.
fn per_follower(
    scenario: &stereoservo::Scenario,
    what: &Bound<'_, PyAny>,
    name: &str,
) -> PyResult<Vec<(usize, Py<PyAny>)>> {
    let ids: Vec<String> = scenario.followers().iter().map(|f| f.id.clone()).collect();
    if let Ok(dict) = what.cast::<PyDict>() {
        dict.iter()
            .map(|(k, v)| {
                let id: String = k.extract()?;
                let index = ids.iter().position(|f| *f == id).ok_or_else(|| {
                    PyValueError::new_err(format!("{name}: no follower `{id}` (followers: {})", ids.join(", ")))
                })?;
                if !v.is_callable() {
                    return Err(PyValueError::new_err(format!("{name}[{id:?}] is not callable")));
                }
                Ok((index, v.unbind()))
            })
            .collect()
    } else if what.is_callable() {
        Ok((0..ids.len()).map(|k| (k, what.clone().unbind())).collect())
    } else {
        Err(PyValueError::new_err(format!(
            "{name} must be a callable or a dict follower id → callable"
        )))
    }
}

/// Runs a scenario closed-loop. Returns (summary.json's text, the
/// timeseries columns, the rows as a 2-D float64 array). `out`: the
/// directory to write the usual outputs to, or `None` for none.
#[pyfunction]
#[pyo3(signature = (scenario, measure = "rendered", out = None, force = false, mcap = true, image_every = 10, controller = None, live = None, realtime = false, estimator = None))]
#[allow(clippy::too_many_arguments)]
fn run<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    measure: &str,
    out: Option<PathBuf>,
    force: bool,
    mcap: bool,
    image_every: usize,
    controller: Option<Bound<'py, PyAny>>,
    live: Option<u16>,
    realtime: bool,
    estimator: Option<Bound<'py, PyAny>>,
) -> PyResult<(String, Vec<String>, Bound<'py, PyAny>)> {
    let measure = measure_kind(measure)?;
    let job = RunJob {
        out,
        force,
        mcap,
        image_every,
        live,
        realtime,
        ..RunJob::new(scenario.inner.clone(), measure)
    };
    let failure = std::sync::Arc::new(std::sync::Mutex::new(None));
    let plugins = Plugins {
        laws: match &controller {
            Some(c) => python_laws(&scenario.inner, c, &failure)?,
            None => Vec::new(),
        },
        estimators: match &estimator {
            Some(e) => python_estimators(&scenario.inner, e, &failure)?,
            None => Vec::new(),
        },
    };
    let outcome = py.detach(|| run_job_with(&job, plugins, || false)).map_err(to_py)?;
    // A Python law's or estimator's own failure first: the run's (a NaN
    // torque) follows from it.
    if let Some(e) = failure.lock().ok().and_then(|mut f| f.take()) {
        return Err(e);
    }
    if let Some(e) = outcome.failure {
        return Err(to_py(e));
    }
    let ts = outcome.timeseries;
    let (rows, cols) = (ts.rows.len(), ts.columns.len());
    let flat: Vec<f64> = ts.rows.into_iter().flatten().collect();
    let table = flat.into_pyarray(py).reshape([rows, cols])?.into_any();
    Ok((outcome.summary.to_string(), ts.columns, table))
}

/// Named images (`"F1_left"`, …, `"overview"`), each H × W × 3 uint8.
type NamedImages<'py> = Vec<(String, Bound<'py, PyAny>)>;

/// Renders every follower's stereo pair and the overview at time `t` of
/// an analytic run. Returns ([(name, H × W × 3 uint8 array)], the text of
/// features.json).
#[pyfunction]
#[pyo3(signature = (scenario, t = 0.0))]
fn render<'py>(py: Python<'py>, scenario: &PyScenario, t: f64) -> PyResult<(NamedImages<'py>, String)> {
    if !(t.is_finite() && t >= 0.0) {
        return Err(PyValueError::new_err(format!("t must be a finite time ≥ 0, got {t}")));
    }
    let sc = &scenario.inner;
    let (frame, features) = py
        .detach(|| -> stereoservo::Result<_> {
            stereoservo::render::check_distinct_colours(sc)?;
            let world = stereoservo::sim::world_at(sc, t)?;
            let ctx = stereoservo::render::GpuContext::new()?;
            let adapter = stereoservo::rendered::adapter_info(&ctx);
            let frame = stereoservo::render::render_frame(&ctx, sc, &world)?;
            let features = stereoservo::record::features::features_document(sc, &world, t, &adapter, &frame.views);
            Ok((frame, features))
        })
        .map_err(to_py)?;
    let rgb = |img: &stereoservo::vision::image::Image| -> PyResult<Bound<'py, PyAny>> {
        let data: Vec<u8> = img.rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
        Ok(data
            .into_pyarray(py)
            .reshape([img.height as usize, img.width as usize, 3])?
            .into_any())
    };
    let mut images = Vec::new();
    for (i, f) in sc.followers().iter().enumerate() {
        for (k, side) in ["left", "right"].into_iter().enumerate() {
            images.push((format!("{}_{side}", f.id), rgb(&frame.views[2 * i + k])?));
        }
    }
    images.push(("overview".into(), rgb(&frame.overview)?));
    Ok((images, features.to_string()))
}

/// The sweep's axes from `vary` (key → values), and how their rows go to
/// Python.
fn sweep_axes(vary: &[(String, Vec<Bound<'_, PyAny>>)]) -> PyResult<(Vec<Axis>, SweepColumns)> {
    if vary.is_empty() {
        return Err(PyValueError::new_err("vary: give at least one key and its values"));
    }
    let mut axes = Vec::with_capacity(vary.len());
    let mut cells = Vec::with_capacity(vary.len());
    for (key, values) in vary {
        if values.is_empty() {
            return Err(PyValueError::new_err(format!("vary[{key:?}]: no values")));
        }
        let literals = values
            .iter()
            .map(|v| toml_literal(key, v))
            .collect::<PyResult<Vec<_>>>()?;
        cells.push(
            values
                .iter()
                .zip(&literals)
                .map(|(v, literal)| AxisCell::of(v, literal))
                .collect::<PyResult<Vec<_>>>()?,
        );
        axes.push(Axis {
            key: key.clone(),
            values: literals,
        });
    }
    let keys = axes.iter().map(|a| a.key.clone()).collect();
    Ok((axes, SweepColumns { keys, cells }))
}

/// The sweep's grid, as `stereoservo sweep` would run it, and how its rows
/// go to Python.
fn sweep_spec(
    vary: &[(String, Vec<Bound<'_, PyAny>>)],
    seeds: u64,
    jobs: Option<usize>,
    measure: &str,
) -> PyResult<(SweepSpec, SweepColumns)> {
    let rendered = measure_kind(measure)? == MeasureKind::Rendered;
    if seeds == 0 {
        return Err(PyValueError::new_err("seeds must be at least 1"));
    }
    let (axes, columns) = sweep_axes(vary)?;
    let spec = SweepSpec {
        axes,
        seeds,
        shard: None,
        rendered,
        jobs: jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .max(1),
    };
    Ok((spec, columns))
}

/// An axis value as a row hands it to Python.
#[derive(Debug, Clone, PartialEq)]
enum Cell {
    Int(i64),
    Float(f64),
    Text(String),
}

/// One value of an axis: the text a row holds for it (`SweepRow::values`,
/// a string without its quotes) and its value in Python.
#[derive(Debug, Clone, PartialEq)]
struct AxisCell {
    text: String,
    value: Cell,
}

impl AxisCell {
    /// The value `v` of `vary`, written as the TOML `literal`: an int, a
    /// float or a str is itself; a bool or a list is the text sweep.csv
    /// holds (`true`, `[0.3, 0.15]`).
    fn of(v: &Bound<'_, PyAny>, literal: &str) -> PyResult<Self> {
        let text = stereoservo::scenario::plain_value(literal);
        let value = if v.is_instance_of::<PyBool>() {
            Cell::Text(text.clone())
        } else if v.is_instance_of::<PyInt>() {
            Cell::Int(v.extract()?)
        } else if v.is_instance_of::<PyFloat>() {
            Cell::Float(v.extract()?)
        } else if v.is_instance_of::<PyString>() {
            Cell::Text(v.extract()?)
        } else {
            Cell::Text(text.clone())
        };
        Ok(Self { text, value })
    }
}

/// How a sweep's rows go to Python: one dict per row, its values typed
/// (the axes' values as `vary` gave them, the seed, counts and `n` ints,
/// the measures floats, the status and signal strings, NaN where a
/// number is missing, as the CSV's empty cell), the columns of sweep.csv and sweep_summary.csv in
/// their order.
struct SweepColumns {
    /// The varied keys.
    keys: Vec<String>,
    /// Per axis, its values.
    cells: Vec<Vec<AxisCell>>,
}

impl SweepColumns {
    /// Axis `axis`'s value whose row text is `text`.
    fn value<'py>(&self, py: Python<'py>, axis: usize, text: &str) -> PyResult<Bound<'py, PyAny>> {
        let cell = self.cells.get(axis).and_then(|c| c.iter().find(|c| c.text == text));
        match cell.map(|c| &c.value) {
            Some(Cell::Int(i)) => i.into_bound_py_any(py),
            Some(Cell::Float(x)) => x.into_bound_py_any(py),
            Some(Cell::Text(s)) => s.into_bound_py_any(py),
            // Not a value of the axis (it is one in every row the
            // library makes): its text.
            None => text.into_bound_py_any(py),
        }
    }

    /// A dict with the varied keys set to a point's `values`.
    fn point<'py>(&self, py: Python<'py>, values: &[String]) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (axis, (key, text)) in self.keys.iter().zip(values).enumerate() {
            d.set_item(key, self.value(py, axis, text)?)?;
        }
        Ok(d)
    }

    /// The rows of sweep.csv.
    fn rows<'py>(&self, py: Python<'py>, rows: &[SweepRow]) -> PyResult<Vec<Bound<'py, PyDict>>> {
        rows.iter()
            .map(|row| {
                let d = self.point(py, &row.values)?;
                d.set_item("seed", row.seed)?;
                // One line, as sweep.csv writes it.
                d.set_item("status", row.status.replace('\n', " "))?;
                for m in stereoservo::sweep::METRICS {
                    let v = (m.get)(&row.metrics);
                    match m.kind {
                        MetricKind::Count if v.is_finite() => d.set_item(m.name, v as u64)?,
                        _ => d.set_item(m.name, v)?,
                    }
                }
                d.set_item(WALL_COLUMN, row.wall_s)?;
                d.set_item(SIGNAL_COLUMN, &row.signal)?;
                Ok(d)
            })
            .collect()
    }

    /// The rows of sweep_summary.csv: per grid point (in order of first
    /// appearance) `n` and the statistics of every metric and the wall
    /// time.
    fn summary<'py>(&self, py: Python<'py>, rows: &[SweepRow]) -> PyResult<Vec<Bound<'py, PyDict>>> {
        stereoservo::sweep::summarise(rows)
            .iter()
            .map(|p| {
                let d = self.point(py, &p.values)?;
                d.set_item("n", p.n)?;
                for (name, s) in stereoservo::sweep::summary_columns().zip(&p.metrics) {
                    for (stat, v) in MetricStats::NAMES.into_iter().zip(s.values()) {
                        d.set_item(format!("{name}_{stat}"), v)?;
                    }
                }
                Ok(d)
            })
            .collect()
    }

    /// The rows of sweep.csv and of sweep_summary.csv.
    fn tables<'py>(&self, py: Python<'py>, rows: &[SweepRow]) -> PyResult<Tables<'py>> {
        Ok((self.rows(py, rows)?, self.summary(py, rows)?))
    }
}

/// A sweep's rows and its summary's, one dict per row.
type Tables<'py> = (Vec<Bound<'py, PyDict>>, Vec<Bound<'py, PyDict>>);

/// Runs `scenario` over the product of `vary`'s axes (key → values, in
/// order, the first outermost) × `seeds` seeds on `jobs` threads, as
/// `stereoservo sweep` does. Returns the rows of sweep.csv and of
/// sweep_summary.csv, typed (`SweepColumns`).
#[pyfunction]
#[pyo3(signature = (scenario, vary, seeds = 3, jobs = None, measure = "rendered"))]
fn sweep<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    vary: Vec<(String, Vec<Bound<'py, PyAny>>)>,
    seeds: u64,
    jobs: Option<usize>,
    measure: &str,
) -> PyResult<Tables<'py>> {
    let (spec, columns) = sweep_spec(&vary, seeds, jobs, measure)?;
    let sc = &scenario.inner;
    let rows = py.detach(|| run_sweep(sc, &spec, &|_, _, _| {})).map_err(to_py)?;
    columns.tables(py, &rows)
}

/// A sweep's point for an executor: its values as sweep.csv holds them,
/// its seed, its scenario's TOML and that scenario's label.
type SweepPoint = (Vec<String>, u64, String, String);

/// The points of a sweep for an executor to run: per grid point (in grid
/// order) its values as sweep.csv holds them, its seed, and its scenario
/// as TOML with its label (what `run_point` takes). Every point validated.
#[pyfunction]
#[pyo3(signature = (scenario, vary, seeds = 3, measure = "rendered"))]
fn sweep_points(
    scenario: &PyScenario,
    vary: Vec<(String, Vec<Bound<'_, PyAny>>)>,
    seeds: u64,
    measure: &str,
) -> PyResult<Vec<SweepPoint>> {
    let (spec, _) = sweep_spec(&vary, seeds, None, measure)?;
    let sc = &scenario.inner;
    let scenarios = spec.check(sc).map_err(to_py)?;
    Ok(spec
        .grid(sc.seed())
        .into_iter()
        .zip(scenarios)
        .map(|(p, s)| {
            let values = p.values.iter().map(|v| stereoservo::scenario::plain_value(v)).collect();
            (values, p.seed, s.to_toml().to_string(), s.source_label().to_string())
        })
        .collect())
}

/// One point of a sweep (a scenario's TOML and its label, from
/// `sweep_points`), run here: its status and metrics as a one-row
/// sweep.csv over no keys, as `stereoservo sweep-point` prints them (the
/// worker's text that `SweepOutput.append` and `sweep_tables` read back
/// with the library's reader).
#[pyfunction]
fn run_point(py: Python<'_>, toml: &str, label: &str, measure: &str) -> PyResult<String> {
    let rendered = measure_kind(measure)? == MeasureKind::Rendered;
    let sc = stereoservo::Scenario::from_toml(toml, label).map_err(to_py)?;
    let (status, metrics) = py.detach(|| stereoservo::sweep::run_point(&sc, rendered));
    Ok(stereoservo::sweep::point_csv(sc.seed(), &status, &metrics))
}

/// The row of a point run elsewhere: its values, seed, `run_point`'s text
/// and its wall time, s.
fn point_row(values: Vec<String>, seed: u64, text: &str, wall_s: f64) -> PyResult<SweepRow> {
    let (status, metrics) = stereoservo::sweep::read_point_csv(text).map_err(to_py)?;
    Ok(SweepRow {
        values,
        seed,
        status,
        metrics,
        wall_s,
        signal: String::new(),
    })
}

/// A point of a sweep: its values as sweep.csv holds them and its seed.
type PointKey = (Vec<String>, u64);

/// A sweep's files in an output directory, for rows run on an executor:
/// sweep.csv appended a row as each arrives, sweep_spec.json, and at the
/// end sweep_summary.csv and sweep.png, as the command line writes them.
#[pyclass(name = "SweepOutput", module = "stereoservo")]
struct PySweepOutput {
    files: stereoservo::sweep::SweepFiles,
    /// How its rows go to Python.
    columns: SweepColumns,
    /// The grid's points in order.
    order: Vec<PointKey>,
    rows: Vec<SweepRow>,
}

#[pymethods]
impl PySweepOutput {
    /// The files of the sweep of `scenario` over `vary` × `seeds` in `out`:
    /// with `resume`, the sweep there goes on (refused, naming what
    /// differs, if it is another); else a new one (`force` replaces an
    /// earlier sweep's files). Returns it and the points whose rows it
    /// already holds (crashed runs aside: they are run again).
    #[staticmethod]
    #[pyo3(signature = (scenario, vary, seeds, measure, out, resume = false, force = false))]
    #[allow(clippy::too_many_arguments)]
    fn open(
        scenario: &PyScenario,
        vary: Vec<(String, Vec<Bound<'_, PyAny>>)>,
        seeds: u64,
        measure: &str,
        out: std::path::PathBuf,
        resume: bool,
        force: bool,
    ) -> PyResult<(Self, Vec<PointKey>)> {
        let (spec, columns) = sweep_spec(&vary, seeds, None, measure)?;
        let sc = &scenario.inner;
        spec.check(sc).map_err(to_py)?;
        let started = stereoservo::sweep::StartedWith::of(sc, &spec);
        let (files, done) = stereoservo::sweep::SweepFiles::open(&out, "sweep", &columns.keys, &started, resume, force)
            .map_err(to_py)?;
        let order = spec
            .grid(sc.seed())
            .into_iter()
            .map(|p| {
                (
                    p.values.iter().map(|v| stereoservo::scenario::plain_value(v)).collect(),
                    p.seed,
                )
            })
            .collect();
        let rows: Vec<_> = done.into_iter().filter(|r| r.status != "crashed").collect();
        let kept = rows.iter().map(|r| (r.values.clone(), r.seed)).collect();
        Ok((
            Self {
                files,
                columns,
                order,
                rows,
            },
            kept,
        ))
    }

    /// A run's row (`run_point`'s text and its wall time, s) appended to
    /// sweep.csv and synced.
    fn append(&mut self, values: Vec<String>, seed: u64, text: &str, wall_s: f64) -> PyResult<()> {
        let row = point_row(values, seed, text, wall_s)?;
        self.files.append(&row).map_err(to_py)?;
        self.rows.push(row);
        Ok(())
    }

    /// The sweep's end: sweep.csv whole and in grid order, the summary and
    /// the figure. Returns the rows of sweep.csv and of sweep_summary.csv
    /// as written, typed (`SweepColumns`).
    fn finish<'py>(&self, py: Python<'py>) -> PyResult<Tables<'py>> {
        let mut rows = Vec::with_capacity(self.order.len());
        for (values, seed) in &self.order {
            match self.rows.iter().rev().find(|r| r.seed == *seed && &r.values == values) {
                Some(r) => rows.push(r.clone()),
                None => {
                    return Err(PyRuntimeError::new_err(format!(
                        "seed {seed} of {} has no row yet",
                        values.join(", ")
                    )));
                }
            }
        }
        self.files.finish(&rows).map_err(to_py)?;
        self.columns.tables(py, &rows)
    }
}

/// The rows of sweep.csv and of sweep_summary.csv (typed, as `sweep`
/// returns them) of the sweep over `vary` (as `sweep_points` took it) run
/// elsewhere: per row its values, seed, `run_point`'s text and wall time
/// (s).
#[pyfunction]
fn sweep_tables<'py>(
    py: Python<'py>,
    vary: Vec<(String, Vec<Bound<'py, PyAny>>)>,
    rows: Vec<(Vec<String>, u64, String, f64)>,
) -> PyResult<Tables<'py>> {
    let (_, columns) = sweep_axes(&vary)?;
    let rows = rows
        .into_iter()
        .map(|(values, seed, text, wall_s)| point_row(values, seed, &text, wall_s))
        .collect::<PyResult<Vec<_>>>()?;
    columns.tables(py, &rows)
}

/// What an episode's follower sees at one control step (the environment's
/// observation and what its reward needs).
#[derive(Debug, Clone, Copy)]
struct StepState {
    t: f64,
    /// e = m_d − m, px (zero while no target).
    e: [f64; 3],
    /// σ of the target point, px (zero while no target).
    sigma: f64,
    q: [f64; 2],
    qdot: [f64; 2],
    /// Whether a target point was known.
    sees: bool,
}

/// The environment's follower: each control step it hands the state to
/// the episode and waits for the torque to apply. A closed channel (the
/// episode dropped or reset) answers NaN, which ends the run.
struct ChannelController {
    states: std::sync::mpsc::SyncSender<StepState>,
    actions: std::sync::mpsc::Receiver<[f64; 2]>,
}

impl stereoservo::control::Controller for ChannelController {
    fn law(&self) -> &str {
        "gymnasium"
    }

    fn step(&mut self, obs: &stereoservo::control::Observation) -> stereoservo::control::Command {
        let (e, sigma, sees) = match obs.target {
            Some(t) => {
                let e = obs.m_d - t.m;
                ([e[0], e[1], e[2]], t.m[2], true)
            }
            None => ([0.0; 3], 0.0, false),
        };
        let state = StepState {
            t: obs.t,
            e,
            sigma,
            q: [obs.q[0], obs.q[1]],
            qdot: [obs.qdot[0], obs.qdot[1]],
            sees,
        };
        let tau = self
            .states
            .send(state)
            .ok()
            .and_then(|_| self.actions.recv().ok())
            .unwrap_or([f64::NAN; 2]);
        stereoservo::control::Command::torque(nalgebra::Vector2::new(tau[0], tau[1]))
    }
}

/// One episode of the Gymnasium environment: the run goes on in a thread
/// of its own, one control step per `step`.
#[pyclass(name = "Episode", module = "stereoservo")]
struct PyEpisode {
    actions: Option<std::sync::mpsc::SyncSender<[f64; 2]>>,
    /// (A mutex only to make the class `Sync`, as Python objects must be.)
    states: std::sync::Mutex<std::sync::mpsc::Receiver<StepState>>,
    run: Option<std::thread::JoinHandle<stereoservo::Result<stereoservo::job::RunOutcome>>>,
    /// Why the run ended, once it has.
    ended: Option<String>,
}

fn state_tuple(s: &StepState) -> (f64, [f64; 3], f64, [f64; 2], [f64; 2], bool) {
    (s.t, s.e, s.sigma, s.q, s.qdot, s.sees)
}

type StateTuple = (f64, [f64; 3], f64, [f64; 2], [f64; 2], bool);

#[pymethods]
impl PyEpisode {
    /// Starts `scenario` with follower `follower` driven by the episode
    /// (the others on the scenario's laws) and returns it with the first
    /// state (t, e, σ, q, q̇, sees).
    #[staticmethod]
    fn start(py: Python<'_>, scenario: &PyScenario, follower: &str, measure: &str) -> PyResult<(Self, StateTuple)> {
        let sc = scenario.inner.clone();
        let index = sc.followers().iter().position(|f| f.id == follower).ok_or_else(|| {
            let ids: Vec<&str> = sc.followers().iter().map(|f| f.id.as_str()).collect();
            PyValueError::new_err(format!("no follower `{follower}` (followers: {})", ids.join(", ")))
        })?;
        let measure = measure_kind(measure)?;
        let (state_tx, states) = std::sync::mpsc::sync_channel(1);
        let (actions, action_rx) = std::sync::mpsc::sync_channel(1);
        let job = RunJob::new(sc, measure);
        job.check().map_err(to_py)?;
        let run = std::thread::spawn(move || {
            let law: Box<dyn stereoservo::control::Controller> = Box::new(ChannelController {
                states: state_tx,
                actions: action_rx,
            });
            let plugins = Plugins {
                laws: vec![(index, law)],
                ..Plugins::default()
            };
            run_job_with(&job, plugins, || false)
        });
        let mut episode = Self {
            actions: Some(actions),
            states: std::sync::Mutex::new(states),
            run: Some(run),
            ended: None,
        };
        match episode.next_state(py)? {
            Some(s) => Ok((episode, state_tuple(&s))),
            None => Err(PyRuntimeError::new_err(episode.ended.clone().unwrap_or_default())),
        }
    }

    /// Applies τ for one control step and returns the next state, or
    /// `None` when the run is over (`ended` says how).
    fn step(&mut self, py: Python<'_>, tau: [f64; 2]) -> PyResult<Option<StateTuple>> {
        if !tau.iter().all(|v| v.is_finite()) {
            return Err(PyValueError::new_err(format!("the action τ = {tau:?} is not finite")));
        }
        let Some(actions) = &self.actions else {
            return Ok(None);
        };
        if actions.send(tau).is_err() {
            return Ok(None);
        }
        Ok(self.next_state(py)?.map(|s| state_tuple(&s)))
    }

    /// Why the run ended ("ok" at the scenario's duration), or `None`
    /// while it goes on.
    #[getter]
    fn ended(&self) -> Option<String> {
        self.ended.clone()
    }

    /// Ends the run now.
    fn close(&mut self, py: Python<'_>) {
        self.actions = None;
        if let Some(run) = self.run.take() {
            let states = &self.states;
            py.detach(|| {
                // The run sees the closed channel at its next step.
                if let Ok(states) = states.lock() {
                    while states.recv().is_ok() {}
                }
                let _ = run.join();
            });
        }
    }
}

impl PyEpisode {
    /// The next state, or `None` (with `ended` set) once the run is over.
    fn next_state(&mut self, py: Python<'_>) -> PyResult<Option<StepState>> {
        let states = &self.states;
        let next = py.detach(|| states.lock().map_err(|_| ()).and_then(|s| s.recv().map_err(|_| ())));
        match next {
            Ok(s) => Ok(Some(s)),
            Err(_) => {
                self.actions = None;
                let outcome = self.run.take().map(|r| r.join());
                self.ended = Some(match outcome {
                    Some(Ok(Ok(o))) => o.failure.map_or("ok".into(), |e| e.to_string()),
                    Some(Ok(Err(e))) => e.to_string(),
                    Some(Err(_)) => "the run panicked".into(),
                    None => "ended".into(),
                });
                Ok(None)
            }
        }
    }
}

impl Drop for PyEpisode {
    fn drop(&mut self) {
        self.actions = None;
        if let Some(run) = self.run.take() {
            if let Ok(states) = self.states.lock() {
                while states.recv().is_ok() {}
            }
            let _ = run.join();
        }
    }
}

#[pymodule]
fn _stereoservo(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_class::<PyObservation>()?;
    m.add_class::<PyEstimatorInput>()?;
    m.add_class::<PyEpisode>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(check_measure, m)?)?;
    m.add_function(wrap_pyfunction!(search_space, m)?)?;
    // The built-in laws' names, in `Law::ALL`'s order.
    m.add("LAWS", PyTuple::new(m.py(), Law::ALL.iter().map(|l| l.name()))?)?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_points, m)?)?;
    m.add_function(wrap_pyfunction!(run_point, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_tables, m)?)?;
    m.add_class::<PySweepOutput>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
