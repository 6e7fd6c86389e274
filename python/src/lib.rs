//! The Python package's native module `mca._mca`: `mca run` and the supervised controller for
//! the Python wrapper in `mca/__init__.py` (which turns dicts into TOML, the summary's JSON into
//! a dict and the trace's CSV into NumPy arrays). Every error is `mca.McaError` with the CLI's
//! message.

use std::path::Path;

use mca_model::{Input, PlatformModel, State, NU, NX};
use mca_scenarios::{Scenario, ScenarioParams};
use mca_sim::faults::Faults;
use mca_config::Config;
use pyo3::create_exception;
use pyo3::prelude::*;
use pyo3::types::PyDict;

// named as `mca.McaError`, where the package exports it, so that an error pickled on a Dask worker
// is the same class again where it is unpickled
create_exception!(mca, McaError, pyo3::exceptions::PyException);

fn err(e: impl std::fmt::Display) -> PyErr {
    McaError::new_err(e.to_string())
}

fn config(toml: &str) -> PyResult<Config> {
    Config::from_toml_str(toml, "<config>").map_err(err)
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
    let mut ctrl =
        mca::controller(&cfg, controller, mode, strategy, qp, table.map(Path::new))
            .map_err(|(_, m)| err(m))?;
    let label = sc.label();
    let (trace, summary) = mca_sim::runner::run(
        &cfg,
        ctrl.as_mut(),
        &label,
        &reference,
        &Faults::none(),
        |_, _, _| {},
    )
    .map_err(err)?;
    let json = serde_json::to_string(&summary).map_err(err)?;
    let mut csv = Vec::new();
    trace.write_csv(&mut csv).map_err(err)?;
    Ok((json, String::from_utf8_lossy(&csv).into_owned()))
}

/// A scenario's reference samples `[long, lat]` at the configuration's step.
#[pyfunction]
#[pyo3(signature = (scenario, config_toml="", duration=None))]
fn reference(scenario: &str, config_toml: &str, duration: Option<f64>) -> PyResult<Vec<[f64; 2]>> {
    let cfg = config(config_toml)?;
    let params = ScenarioParams {
        duration,
        ..ScenarioParams::default()
    };
    let sc = Scenario::parse(scenario, &params).map_err(err)?;
    let r = sc.reference_for(&cfg.scenario()).map_err(err)?;
    Ok(r.samples.iter().map(|s| [s[0], s[1]]).collect())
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

    /// One step on: `(x_next, [f_long, f_lat])` (the specific force of `x`).
    fn step(&self, x: Vec<f64>, u: Vec<f64>) -> PyResult<(Vec<f64>, Vec<f64>)> {
        if x.len() != NX || u.len() != NU {
            return Err(err(format!(
                "x has {} values and u {}: the model has {NX} states and {NU} inputs",
                x.len(),
                u.len()
            )));
        }
        let xs = State::from_column_slice(&x);
        let f = self.model.output(&xs);
        let next = self.model.step(&xs, &Input::from_column_slice(&u));
        Ok((next.as_slice().to_vec(), vec![f[0], f[1]]))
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
        let inner =
            mca::supervised(&cfg, controller, mode, strategy, qp, table.map(Path::new))
                .map_err(|(_, m)| err(m))?;
        Ok(Self { inner })
    }

    /// The most reference samples a step takes (the horizon + 1).
    #[getter]
    fn window(&self) -> usize {
        self.inner.window_len()
    }

    /// One supervised step: the state (12 values), the reference from now on (1 to horizon + 1
    /// pairs `[long, lat]`); returns the command sent (4 values) and the report.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        x: Vec<f64>,
        reference: Vec<[f64; 2]>,
    ) -> PyResult<(Vec<f64>, Bound<'py, PyDict>)> {
        if x.len() != NX {
            return Err(err(format!("x has {} values, the state {NX}", x.len())));
        }
        let xs = State::from_column_slice(&x);
        let st = mca::step_samples(&mut self.inner, &xs, reference.len(), |k| reference[k])
            .map_err(|(_, m)| err(m))?;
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
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_class::<Model>()?;
    m.add_function(wrap_pyfunction!(reference, m)?)?;
    m.add_class::<Controller>()?;
    Ok(())
}
