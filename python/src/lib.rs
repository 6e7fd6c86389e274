//! The Python package's native module `mca._mca`: `mca run` and the supervised controller for
//! the Python wrapper in `mca/__init__.py` (which turns dicts into TOML, the summary's JSON into
//! a dict and the trace's CSV into NumPy arrays). Every error is `mca.McaError` with the CLI's
//! message.

use std::path::Path;

use mca_model::{Input, Output, PlatformModel, State, NU, NU4, NX, NX4, NY};
use mca_scenarios::{Scenario, ScenarioParams};
use mca_sim::faults::Faults;
use mca_config::Config;
use pyo3::create_exception;
use pyo3::prelude::*;
use pyo3::types::PyDict;

// named as `mca.McaError` and its kinds, where the package exports them, so that an error
// pickled on a Dask worker is the same class again where it is unpickled
create_exception!(mca, McaError, pyo3::exceptions::PyException);
create_exception!(mca, ConfigError, McaError);
create_exception!(mca, InputError, McaError);
create_exception!(mca, SolverError, McaError);

/// An error of an argument or a value given (a state, a reference, a scenario, a name).
fn err(e: impl std::fmt::Display) -> PyErr {
    InputError::new_err(e.to_string())
}

fn config_err(e: impl std::fmt::Display) -> PyErr {
    ConfigError::new_err(e.to_string())
}

/// The C interface's error code and message as the exception of its kind.
fn coded((code, msg): (i32, String)) -> PyErr {
    match code {
        mca::MCA_ERR_CONFIG => ConfigError::new_err(msg),
        mca::MCA_ERR_CONTROLLER => SolverError::new_err(msg),
        _ => InputError::new_err(msg),
    }
}

/// A state of the paper's 12 values (heave and yaw at 0) or of all 18.
fn state_of(x: &[f64]) -> PyResult<State> {
    let mut s = State::zeros();
    match x.len() {
        NX4 | NX => s.as_mut_slice()[..x.len()].copy_from_slice(x),
        n => {
            return Err(err(format!(
                "x has {n} values: a state has {NX4} (4-DoF) or {NX} (6-DoF)"
            )))
        }
    }
    Ok(s)
}

/// A command of the paper's 4 values or of all 6.
fn input_of(u: &[f64]) -> PyResult<Input> {
    let mut v = Input::zeros();
    match u.len() {
        NU4 | NU => v.as_mut_slice()[..u.len()].copy_from_slice(u),
        n => {
            return Err(err(format!(
                "u has {n} values: a command has {NU4} (4-DoF) or {NU} (6-DoF)"
            )))
        }
    }
    Ok(v)
}

/// A reference sample `[long, lat]` or `[long, lat, vert, yaw_rate]`.
fn sample_of(k: usize, r: &[f64]) -> PyResult<Output> {
    match r.len() {
        2 => Ok(mca_model::planar(r[0], r[1])),
        NY => Ok(Output::from_column_slice(r)),
        n => Err(err(format!(
            "reference sample {k} has {n} values: [long, lat] or [long, lat, vert, yaw_rate]"
        ))),
    }
}

fn config(toml: &str) -> PyResult<Config> {
    Config::from_toml_str(toml, "<config>").map_err(config_err)
}

/// The effective configuration of `config_toml` (every key, defaults included) as TOML.
#[pyfunction]
#[pyo3(signature = (config_toml=""))]
fn effective_config(config_toml: &str) -> PyResult<String> {
    Ok(config(config_toml)?.to_toml())
}

/// One supervised closed-loop run, as `mca run`: `(summary JSON, trace CSV)`.
#[pyfunction]
#[pyo3(signature = (scenario, controller="nmpc", mode=None, strategy=None, qp=None, table=None, config_toml="", duration=None))]
#[allow(clippy::too_many_arguments)]
fn run(
    scenario: &str,
    controller: &str,
    mode: Option<&str>,
    strategy: Option<&str>,
    qp: Option<&str>,
    table: Option<&str>,
    config_toml: &str,
    duration: Option<f64>,
) -> PyResult<(String, String)> {
    let cfg = config(config_toml)?;
    let params = ScenarioParams {
        duration,
        ..ScenarioParams::default()
    };
    let sc = Scenario::parse(scenario, &params).map_err(err)?;
    let reference = sc.reference_for(&cfg.scenario()).map_err(err)?;
    let mut ctrl = mca::controller(&cfg, controller, mode, strategy, qp, table.map(Path::new))
        .map_err(coded)?;
    let label = sc.label();
    let (trace, summary) = mca_sim::runner::run(
        &cfg,
        ctrl.as_mut(),
        &label,
        &reference,
        &Faults::none(),
        |_, _, _| {},
    )
    .map_err(|e| SolverError::new_err(e.to_string()))?;
    let json = serde_json::to_string(&summary).map_err(err)?;
    let mut csv = Vec::new();
    trace.write_csv(&mut csv).map_err(err)?;
    Ok((json, String::from_utf8_lossy(&csv).into_owned()))
}

/// A scenario's reference samples at the configuration's step: `[long, lat]` in 4-DoF,
/// `[long, lat, vert, yaw_rate]` in 6-DoF.
#[pyfunction]
#[pyo3(signature = (scenario, config_toml="", duration=None))]
fn reference(scenario: &str, config_toml: &str, duration: Option<f64>) -> PyResult<Vec<Vec<f64>>> {
    let cfg = config(config_toml)?;
    let params = ScenarioParams {
        duration,
        ..ScenarioParams::default()
    };
    let sc = Scenario::parse(scenario, &params).map_err(err)?;
    let r = sc.reference_for(&cfg.scenario()).map_err(err)?;
    let ny = cfg.model().dof().ny();
    Ok(r.samples.iter().map(|s| s.as_slice()[..ny].to_vec()).collect())
}

/// The configuration's platform model, discretised once.
#[pyclass(frozen)]
struct Model {
    model: PlatformModel,
}

#[pymethods]
impl Model {
    #[new]
    #[pyo3(signature = (config_toml=""))]
    fn new(config_toml: &str) -> PyResult<Self> {
        let cfg = config(config_toml)?;
        Ok(Self {
            model: PlatformModel::new(&cfg.model()),
        })
    }

    /// One step on: `(x_next, f)`, `f` what the driver feels at `x`
    /// (`[f_long, f_lat, f_vert - g, omega_yaw]`); `x_next` has as many values as `x`.
    fn step(&self, x: Vec<f64>, u: Vec<f64>) -> PyResult<(Vec<f64>, Vec<f64>)> {
        let xs = state_of(&x)?;
        let f = self.model.output(&xs);
        let next = self.model.step(&xs, &input_of(&u)?);
        Ok((next.as_slice()[..x.len()].to_vec(), f.as_slice().to_vec()))
    }
}

/// A supervised controller, as `mca run` steps it (the C library's, [`mca::supervised`]).
#[pyclass(unsendable)]
struct Controller {
    inner: mca_cueing::SupervisedController<'static>,
}

#[pymethods]
impl Controller {
    #[new]
    #[pyo3(signature = (controller="nmpc", mode=None, strategy=None, qp=None, table=None, config_toml=""))]
    fn new(
        controller: &str,
        mode: Option<&str>,
        strategy: Option<&str>,
        qp: Option<&str>,
        table: Option<&str>,
        config_toml: &str,
    ) -> PyResult<Self> {
        let cfg = config(config_toml)?;
        let inner = mca::supervised(&cfg, controller, mode, strategy, qp, table.map(Path::new))
            .map_err(coded)?;
        Ok(Self { inner })
    }

    /// The most reference samples a step takes (the horizon + 1).
    #[getter]
    fn window(&self) -> usize {
        self.inner.window_len()
    }

    /// The degrees of freedom cued: 4 or 6 (`platform.dof`).
    #[getter]
    fn dof(&self) -> u8 {
        self.inner.supervisor().rule().dof().number()
    }

    /// One supervised step: the state (12 values in 4-DoF, or 18), the reference from now on
    /// (1 to horizon + 1 samples `[long, lat]` or `[long, lat, vert, yaw_rate]`); returns the
    /// command sent (6 values: heave and yaw 0 in 4-DoF) and the report.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        x: Vec<f64>,
        reference: Vec<Vec<f64>>,
    ) -> PyResult<(Vec<f64>, Bound<'py, PyDict>)> {
        let xs = state_of(&x)?;
        let mut samples = Vec::with_capacity(reference.len());
        for (k, r) in reference.iter().enumerate() {
            samples.push(sample_of(k, r)?);
        }
        let st = mca::step_samples(&mut self.inner, &xs, samples.len(), |k| samples[k])
            .map_err(coded)?;
        let d = PyDict::new(py);
        d.set_item("status", st.report.status.as_str())?;
        d.set_item("iterations", st.report.iterations)?;
        d.set_item("qp_iterations", st.report.qp_iterations)?;
        d.set_item("fallback", st.supervisor.rung.as_str())?;
        d.set_item("supervisor", st.supervisor.state.as_str())?;
        d.set_item("admissible", st.supervisor.admissible)?;
        d.set_item("solve_us", st.solve_us)?;
        Ok((st.u.as_slice().to_vec(), d))
    }

    /// Back to the start.
    fn reset(&mut self) {
        self.inner.reset();
    }
}

#[pymodule]
fn _mca(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("McaError", m.py().get_type::<McaError>())?;
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add("SolverError", m.py().get_type::<SolverError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("STATE_NAMES", mca_model::STATE_NAMES.to_vec())?;
    m.add("INPUT_NAMES", mca_model::INPUT_NAMES.to_vec())?;
    m.add("OUTPUT_NAMES", mca_model::OUTPUT_NAMES.to_vec())?;
    m.add_function(wrap_pyfunction!(effective_config, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_class::<Model>()?;
    m.add_function(wrap_pyfunction!(reference, m)?)?;
    m.add_class::<Controller>()?;
    Ok(())
}
