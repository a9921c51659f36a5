//! `raytree._raytree`: the thin PyO3 layer under the Python package `raytree`. Options arrive
//! as the command line's flags (the package's `__init__.py` turns keyword arguments into
//! them), so a Python render parses, loads, renders and writes through the very code of
//! `raytree render` ([`raytree::cli::session`]): same defaults, same checks, same messages,
//! the same EXR bits.

use std::ffi::OsString;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Mutex};
use std::time::Duration;

use glam::Vec3;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray2};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use raytree::accel::Ray;
use raytree::cli::session::Session;
use raytree::cli::CliError;

pyo3::create_exception!(
    _raytree,
    SceneError,
    pyo3::exceptions::PyException,
    "A scene file (or environment map) that cannot be loaded: malformed, truncated, \
     unsupported; the message names the file and the problem."
);

/// The CLI's error as the Python exception of its kind: bad files (scenes, maps, merge parts)
/// raise `SceneError`, bad options `ValueError`, unwritable outputs `OSError`, the rest
/// `RuntimeError`.
fn to_py(e: CliError) -> PyErr {
    let message = e.to_string();
    match e {
        CliError::Scene(_) | CliError::Camera(_) => SceneError::new_err(message),
        CliError::Usage(_) => PyValueError::new_err(message),
        CliError::Output(_)
        | CliError::Stdout(_)
        | CliError::Merge(raytree::film::merge::MergeError::Write(_)) => {
            PyOSError::new_err(message)
        }
        // A missing, foreign or overlapping part is a bad input file, as a bad scene is.
        CliError::Merge(_) => SceneError::new_err(message),
        _ => PyRuntimeError::new_err(message),
    }
}

/// How often a waiting render looks for Ctrl-C.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

fn os_args(args: Vec<String>) -> Vec<OsString> {
    args.into_iter().map(OsString::from).collect()
}

/// A scene loaded and built once (`raytree.load`), rendered as often as asked.
#[pyclass(module = "raytree._raytree", name = "NativeScene")]
struct NativeScene {
    session: Mutex<Session>,
}

impl NativeScene {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Session>> {
        self.session
            .lock()
            .map_err(|_| PyRuntimeError::new_err("the scene is unusable after a failed render"))
    }
}

#[pymethods]
impl NativeScene {
    /// Loads as `raytree render ARGS` would (the GIL released while loading).
    #[new]
    fn new(py: Python<'_>, args: Vec<String>) -> PyResult<NativeScene> {
        let args = os_args(args);
        let session = py.detach(|| Session::load(&args)).map_err(to_py)?;
        Ok(NativeScene {
            session: Mutex::new(session),
        })
    }

    /// `raytree info --json` of the scene, as a JSON string.
    fn info_json(&self) -> PyResult<String> {
        let info = self.lock()?.info().map_err(to_py)?;
        Ok(info.to_string())
    }

    /// The loader's warnings.
    fn warnings(&self) -> PyResult<Vec<String>> {
        Ok(self.lock()?.warnings())
    }

    /// Renders with the render options `args`, on a thread of its own while this one waits
    /// with the GIL released, checking for signals every few milliseconds: Ctrl-C
    /// (KeyboardInterrupt) cancels the render, which stops within a band of rows.
    fn render(&self, py: Python<'_>, args: Vec<String>) -> PyResult<NativeImage> {
        let args = os_args(args);
        let cancel = AtomicBool::new(false);
        let image = std::thread::scope(|scope| {
            let (done, finished) = mpsc::channel();
            let (session, args, cancel) = (&self.session, &args, &cancel);
            scope.spawn(move || {
                let result = match session.lock() {
                    Ok(mut s) => s.render(args, cancel),
                    Err(_) => Err(CliError::Usage(
                        "the scene is unusable after a failed render".into(),
                    )),
                };
                // The receiver waits until this is sent (or has returned an error already).
                let _ = done.send(result);
            });
            let mut finished = finished;
            loop {
                // The receiver goes into the GIL-free wait and comes back (it is not Sync).
                let (back, got) = py.detach(move || {
                    let got = finished.recv_timeout(SIGNAL_POLL);
                    (finished, got)
                });
                finished = back;
                match got {
                    Ok(result) => return result.map_err(to_py),
                    Err(mpsc::RecvTimeoutError::Timeout) => {
                        if let Err(interrupt) = py.check_signals() {
                            cancel.store(true, Ordering::Relaxed);
                            // The scope joins the render thread, which now skips what is left.
                            return Err(interrupt);
                        }
                    }
                    Err(mpsc::RecvTimeoutError::Disconnected) => {
                        return Err(PyRuntimeError::new_err("the render thread stopped"))
                    }
                }
            }
        })?;
        Ok(NativeImage { image })
    }

    /// `raytree explain --json` of a pixel (`args` with `--pixel X,Y`), as a JSON string.
    fn explain_json(&self, py: Python<'_>, args: Vec<String>) -> PyResult<String> {
        let args = os_args(args);
        let session = self.lock()?;
        let report = py.detach(|| session.explain(&args)).map_err(to_py)?;
        Ok(report.to_string())
    }

    /// Closest hits of N rays (N×3 origins and directions, one tmin and tmax): t (∞ for a
    /// miss), triangle, primitive and instance (−1 for a miss), barycentrics (u, v) and the
    /// geometric normal.
    fn trace<'py>(
        &self,
        py: Python<'py>,
        origins: PyReadonlyArray2<'py, f32>,
        directions: PyReadonlyArray2<'py, f32>,
        tmin: f32,
        tmax: f32,
    ) -> PyResult<Bound<'py, PyDict>> {
        let rays = rays_of(&origins, &directions, tmin, tmax)?;
        let session = self.lock()?;
        let hits = py.detach(|| session.trace(&rays));
        let n = hits.len();
        let mut t = Array1::from_elem(n, f32::INFINITY);
        let mut triangle = Array1::from_elem(n, -1i64);
        let mut primitive = Array1::from_elem(n, -1i64);
        let mut instance = Array1::from_elem(n, -1i64);
        let mut uv = Array2::zeros((n, 2));
        let mut normal = Array2::zeros((n, 3));
        for (i, h) in hits.iter().enumerate() {
            if let Some(h) = h {
                t[i] = h.hit.t;
                triangle[i] = i64::from(h.hit.triangle);
                primitive[i] = i64::from(h.hit.primitive);
                instance[i] = i64::from(h.hit.instance);
                uv[[i, 0]] = h.hit.u;
                uv[[i, 1]] = h.hit.v;
                for k in 0..3 {
                    normal[[i, k]] = h.normal[k];
                }
            }
        }
        let d = PyDict::new(py);
        d.set_item("t", t.into_pyarray(py))?;
        d.set_item("triangle", triangle.into_pyarray(py))?;
        d.set_item("primitive", primitive.into_pyarray(py))?;
        d.set_item("instance", instance.into_pyarray(py))?;
        d.set_item("uv", uv.into_pyarray(py))?;
        d.set_item("normal", normal.into_pyarray(py))?;
        Ok(d)
    }

    /// Whether anything lies on each of N rays within [tmin, tmax].
    fn occluded<'py>(
        &self,
        py: Python<'py>,
        origins: PyReadonlyArray2<'py, f32>,
        directions: PyReadonlyArray2<'py, f32>,
        tmin: f32,
        tmax: f32,
    ) -> PyResult<Bound<'py, numpy::PyArray1<bool>>> {
        let rays = rays_of(&origins, &directions, tmin, tmax)?;
        let session = self.lock()?;
        let hit = py.detach(|| session.occluded(&rays));
        Ok(Array1::from(hit).into_pyarray(py))
    }
}

/// Rays from N×3 arrays of origins and directions.
fn rays_of(
    origins: &PyReadonlyArray2<'_, f32>,
    directions: &PyReadonlyArray2<'_, f32>,
    tmin: f32,
    tmax: f32,
) -> PyResult<Vec<Ray>> {
    let (o, d) = (origins.as_array(), directions.as_array());
    if o.ncols() != 3 || d.ncols() != 3 || o.nrows() != d.nrows() {
        return Err(PyValueError::new_err(format!(
            "origins and directions must both be N×3 (got {:?} and {:?})",
            o.shape(),
            d.shape()
        )));
    }
    if !(tmin.is_finite() && tmin >= 0.0 && tmax >= tmin) {
        return Err(PyValueError::new_err(format!(
            "tmin must be finite and ≥ 0 and tmax ≥ tmin (got {tmin}, {tmax})"
        )));
    }
    (0..o.nrows())
        .map(|i| {
            let origin = Vec3::new(o[[i, 0]], o[[i, 1]], o[[i, 2]]);
            let dir = Vec3::new(d[[i, 0]], d[[i, 1]], d[[i, 2]]);
            if !origin.is_finite() || !dir.is_finite() || dir == Vec3::ZERO {
                return Err(PyValueError::new_err(format!(
                    "ray {i}: origins must be finite and directions finite and non-zero"
                )));
            }
            Ok(Ray {
                origin,
                dir,
                tmin,
                tmax,
            })
        })
        .collect()
}

/// A rendered image: its layers as numpy arrays, and its EXR as `raytree render` writes it.
#[pyclass(module = "raytree._raytree", name = "NativeImage")]
struct NativeImage {
    image: raytree::cli::session::Image,
}

#[pymethods]
impl NativeImage {
    #[getter]
    fn width(&self) -> u32 {
        self.image.film.width()
    }

    #[getter]
    fn height(&self) -> u32 {
        self.image.film.height()
    }

    /// The layer `name` as a H×W×C (or H×W) array, one copy out of the film: `rgba`
    /// (float32), `depth`, `normal`, `albedo` (float32), `object_id`, `material_id`,
    /// `tree_depth` (uint32).
    fn layer<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        let film = &self.image.film;
        let (h, w) = (film.height() as usize, film.width() as usize);
        let px = film.pixels();
        let floats = |c: usize, f: &dyn Fn(&raytree::film::PixelSample, &mut Vec<f32>)| {
            let mut v = Vec::with_capacity(h * w * c);
            for p in px {
                f(p, &mut v);
            }
            v
        };
        let shaped = |v: Vec<f32>, c: usize| -> PyResult<Bound<'py, PyAny>> {
            let a = Array3::from_shape_vec((h, w, c), v)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            Ok(a.into_pyarray(py).into_any())
        };
        let ids = |f: &dyn Fn(&raytree::film::PixelSample) -> u32| -> PyResult<Bound<'py, PyAny>> {
            let a = Array2::from_shape_vec((h, w), px.iter().map(f).collect())
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            Ok(a.into_pyarray(py).into_any())
        };
        match name {
            "rgba" => shaped(
                floats(4, &|p, v| {
                    v.extend_from_slice(&p.color);
                    v.push(p.alpha);
                }),
                4,
            ),
            "depth" => {
                let a = Array2::from_shape_vec((h, w), px.iter().map(|p| p.depth).collect())
                    .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
                Ok(a.into_pyarray(py).into_any())
            }
            "normal" => shaped(floats(3, &|p, v| v.extend_from_slice(&p.normal)), 3),
            "albedo" => shaped(floats(3, &|p, v| v.extend_from_slice(&p.albedo)), 3),
            "object_id" => ids(&|p| p.object_id),
            "material_id" => ids(&|p| p.material_id),
            "tree_depth" => ids(&|p| p.tree_depth),
            other => Err(pyo3::exceptions::PyKeyError::new_err(format!(
                "no layer '{other}' (rgba, depth, normal, albedo, object_id, material_id, \
                 tree_depth)"
            ))),
        }
    }

    /// The render's statistics: rays by kind, threads, seconds, samples per pixel.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.image.stats;
        let d = PyDict::new(py);
        d.set_item("primary_rays", s.rays.primary)?;
        d.set_item("reflection_rays", s.rays.reflection)?;
        d.set_item("refraction_rays", s.rays.refraction)?;
        d.set_item("shadow_rays", s.rays.shadow)?;
        d.set_item("threads", s.threads)?;
        d.set_item("trace_seconds", s.seconds)?;
        d.set_item("render_seconds", self.image.render_seconds)?;
        d.set_item("spp", self.image.spp)?;
        Ok(d)
    }

    /// Writes the EXR as `raytree render` does (the GIL released while writing).
    fn write_exr(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.image.write_exr(&path)).map_err(to_py)
    }

    /// Writes the sRGB preview PNG as `raytree render --preview` does.
    fn preview_png(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.image.write_preview(&path)).map_err(to_py)
    }
}

/// Joins the parts of a tiled or cropped render as `raytree merge PARTS -o OUTPUT` does.
#[pyfunction]
fn merge(py: Python<'_>, parts: Vec<PathBuf>, output: PathBuf) -> PyResult<()> {
    let mut args: Vec<OsString> = parts.into_iter().map(OsString::from).collect();
    args.push("-o".into());
    args.push(output.into());
    py.detach(|| raytree::cli::session::merge(&args))
        .map_err(to_py)
}

#[pymodule]
fn _raytree(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_class::<NativeScene>()?;
    m.add_class::<NativeImage>()?;
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
