//! NumPy arrays in and out: state arguments of shape `(..., width)` checked for their width
//! and finiteness, broadcast together over their leading dimensions as NumPy broadcasts, and a
//! per-state function evaluated over the broadcast states (in parallel, GIL released, for a
//! batch).

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArrayDyn, PyArrayLike, PyArrayMethods, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyMemoryError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use rayon::prelude::*;
use std::borrow::Cow;
use std::sync::Mutex;

/// An array argument: anything `numpy.asarray(x, dtype=float64)` accepts.
pub type ArrayArg<'py> = PyArrayLike<'py, f64, IxDyn, AllowTypeChange>;

/// Batches below this many states run on the calling thread (a thread pool costs more).
const PARALLEL_FROM: usize = 64;

/// One state argument, row-major: `leading` states of `width` values each.
pub struct StateArg<'a> {
    name: &'static str,
    data: Cow<'a, [f64]>,
    leading: Vec<usize>,
    width: usize,
}

/// A state argument as passed. A small row-major float64 array is copied (cheaper than
/// registering a borrow with NumPy, which a single-state call would pay per argument);
/// anything else is viewed through NumPy's conversion.
pub enum Arg<'py> {
    /// The values and the shape.
    Copied(Vec<f64>, Vec<usize>),
    /// A borrowed or converted array.
    Viewed(ArrayArg<'py>),
}

/// Arrays up to this many values are copied by [`Arg::extract`].
const COPY_UP_TO: usize = 256;

impl<'py> Arg<'py> {
    /// `value` (a NumPy array or anything `numpy.asarray` takes), argument `name`.
    pub fn extract(name: &'static str, value: &Bound<'py, PyAny>) -> PyResult<Self> {
        if let Ok(array) = value.cast::<PyArrayDyn<f64>>()
            && array.is_c_contiguous()
            && array.len() <= COPY_UP_TO
            && let Ok(values) = array.to_vec()
        {
            return Ok(Arg::Copied(values, array.shape().to_vec()));
        }
        value
            .extract()
            .map(Arg::Viewed)
            .map_err(|e| PyTypeError::new_err(format!("{name}: not an array of numbers ({e})")))
    }
}

impl<'a> StateArg<'a> {
    /// `array` as states of `width` values (`what`: what the values are, for the error).
    pub fn new(
        name: &'static str,
        array: &'a ArrayArg<'_>,
        width: usize,
        what: impl FnOnce() -> String,
    ) -> PyResult<Self> {
        // Borrowed only when row-major: `as_slice` also takes Fortran order, which would read
        // the states transposed.
        let data = match array.is_c_contiguous().then(|| array.as_slice()) {
            Some(Ok(s)) => Cow::Borrowed(s),
            _ => Cow::Owned(array.as_array().iter().copied().collect()),
        };
        Self::checked(name, data, array.shape(), width, what)
    }

    /// [`StateArg::new`] of an [`Arg`].
    pub fn of(
        name: &'static str,
        arg: &'a Arg<'_>,
        width: usize,
        what: impl FnOnce() -> String,
    ) -> PyResult<Self> {
        match arg {
            Arg::Copied(values, shape) => {
                Self::checked(name, Cow::Borrowed(values), shape, width, what)
            }
            Arg::Viewed(array) => Self::new(name, array, width, what),
        }
    }

    fn checked(
        name: &'static str,
        data: Cow<'a, [f64]>,
        shape: &[usize],
        width: usize,
        what: impl FnOnce() -> String,
    ) -> PyResult<Self> {
        if shape.last().copied() != Some(width) {
            return Err(PyValueError::new_err(format!(
                "{name} has shape {shape:?}: its last dimension must be {width} ({})",
                what()
            )));
        }
        if let Some(k) = data.iter().position(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "{name}{:?} is {}: every value must be finite",
                unravel(k, shape),
                data[k]
            )));
        }
        Ok(Self {
            name,
            data,
            leading: shape[..shape.len() - 1].to_vec(),
            width,
        })
    }

    /// The values of state `k` (an index into this argument's own states).
    pub fn state(&self, k: usize) -> &[f64] {
        &self.data[k * self.width..(k + 1) * self.width]
    }
}

/// A flat index of an array of `shape` as NumPy's index tuple.
fn unravel(mut k: usize, shape: &[usize]) -> Vec<usize> {
    let mut index = vec![0; shape.len()];
    for (d, &n) in shape.iter().enumerate().rev() {
        index[d] = k % n.max(1);
        k /= n.max(1);
    }
    index
}

/// The states of several arguments broadcast together over their leading dimensions.
pub struct Broadcast {
    /// The broadcast leading shape.
    pub shape: Vec<usize>,
    /// Per argument, its stride (in states) along each broadcast dimension (0: repeated).
    strides: Vec<Vec<usize>>,
}

impl Broadcast {
    /// NumPy's rule: leading shapes aligned on the right, each dimension equal or 1.
    pub fn of(args: &[&StateArg<'_>]) -> PyResult<Self> {
        let ndim = args.iter().map(|a| a.leading.len()).max().unwrap_or(0);
        let mut shape = vec![1; ndim];
        for a in args {
            let offset = ndim - a.leading.len();
            for (d, &n) in a.leading.iter().enumerate() {
                let s = &mut shape[offset + d];
                if *s == 1 {
                    *s = n;
                } else if n != 1 && n != *s {
                    let shapes: Vec<String> = (args.iter())
                        .map(|a| format!("{} {:?}", a.name, a.leading))
                        .collect();
                    return Err(PyValueError::new_err(format!(
                        "the leading dimensions do not broadcast together: {}",
                        shapes.join(", ")
                    )));
                }
            }
        }
        let strides = args
            .iter()
            .map(|a| {
                let offset = ndim - a.leading.len();
                let mut strides = vec![0; ndim];
                let mut step = 1;
                for d in (0..a.leading.len()).rev() {
                    if a.leading[d] != 1 {
                        strides[offset + d] = step;
                    }
                    step *= a.leading[d];
                }
                strides
            })
            .collect();
        Ok(Self { shape, strides })
    }

    /// The number of broadcast states.
    pub fn count(&self) -> usize {
        self.shape.iter().product()
    }

    /// The index into argument `arg`'s own states of broadcast state `k`.
    fn index(&self, arg: usize, mut k: usize) -> usize {
        let strides = &self.strides[arg];
        let mut index = 0;
        for d in (0..self.shape.len()).rev() {
            let n = self.shape[d];
            index += (k % n) * strides[d];
            k /= n;
        }
        index
    }
}

/// Evaluates `f(states, out)` at every broadcast state of `args`, `width` outputs each, into
/// one row-major buffer; returns it with the leading shape. `f` gets a workspace (`shared`'s
/// for a single state when it is free, else one from `workspace`, once per thread) and says
/// why a state failed; the failing state of lowest index is named. The lock on `shared` is
/// never held with the GIL released (a second thread would wait for it holding the GIL).
pub fn evaluate<W, F>(
    py: Python<'_>,
    args: &[&StateArg<'_>],
    width: usize,
    workspace: impl Fn() -> W + Sync + Send,
    shared: Option<&Mutex<W>>,
    f: F,
) -> PyResult<(Vec<f64>, Vec<usize>)>
where
    W: Send,
    F: Fn(&mut W, &[&[f64]], &mut [f64]) -> Result<(), String> + Sync + Send,
{
    if args.iter().all(|a| a.leading.is_empty()) {
        // One state: no broadcast to work out.
        let mut out = vec![0.0; width];
        let states: Vec<&[f64]> = args.iter().map(|a| &a.data[..]).collect();
        let result = match shared.and_then(|m| m.try_lock().ok()) {
            Some(mut guard) => f(&mut guard, &states, &mut out),
            None => f(&mut workspace(), &states, &mut out),
        };
        return result
            .map(|()| (out, Vec::new()))
            .map_err(PyValueError::new_err);
    }
    let broadcast = Broadcast::of(args)?;
    let count = broadcast.count();
    let too_large = || {
        PyMemoryError::new_err(format!(
            "the states broadcast to shape {:?} × {width} values: too large to allocate",
            broadcast.shape
        ))
    };
    let size = count.checked_mul(width).ok_or_else(too_large)?;
    let mut out = Vec::new();
    out.try_reserve_exact(size).map_err(|_| too_large())?;
    out.resize(size, 0.0);
    // A state's slot (a zero width still walks no slots: nothing to evaluate).
    let slot = width.max(1);
    let state = |w: &mut W, k: usize, o: &mut [f64]| -> Result<(), (usize, String)> {
        let mut states: [&[f64]; 4] = [&[]; 4];
        for (a, arg) in args.iter().enumerate() {
            states[a] = arg.state(broadcast.index(a, k));
        }
        f(w, &states[..args.len()], o).map_err(|e| (k, e))
    };
    let result = if count < PARALLEL_FROM {
        let mut evaluate_all =
            |w: &mut W| (out.chunks_mut(slot).enumerate()).try_for_each(|(k, o)| state(w, k, o));
        match shared.and_then(|m| m.try_lock().ok()) {
            Some(mut guard) => evaluate_all(&mut guard),
            None => evaluate_all(&mut workspace()),
        }
    } else {
        py.detach(|| {
            let chunk = (count / (4 * rayon::current_num_threads())).clamp(16, 4096);
            let first_failure = (out.par_chunks_mut(chunk * slot).enumerate())
                .map_init(&workspace, |w, (c, block)| {
                    (block.chunks_mut(slot).enumerate())
                        .try_for_each(|(i, o)| state(w, c * chunk + i, o))
                        .err()
                })
                .flatten()
                .min_by_key(|(k, _)| *k);
            first_failure.map_or(Ok(()), Err)
        })
    };
    match result {
        Ok(()) => Ok((out, broadcast.shape)),
        Err((k, message)) => {
            let at = match broadcast.shape.is_empty() {
                true => String::new(),
                false => format!("state {:?}: ", unravel(k, &broadcast.shape)),
            };
            Err(PyValueError::new_err(format!("{at}{message}")))
        }
    }
}

/// A row-major buffer as an array of `leading` + `tail` shape.
pub fn to_array<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    leading: &[usize],
    tail: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if leading.is_empty() && tail.len() == 1 {
        // One state's vector: NumPy's own buffer, filled by one copy (half the cost of the
        // general path, whose array is built from a shape object).
        return Ok(numpy::PyArray1::from_slice(py, &data).to_dyn().clone());
    }
    let shape: Vec<usize> = leading.iter().chain(tail).copied().collect();
    let array = ArrayD::from_shape_vec(IxDyn(&shape), data)
        .map_err(|e| PyValueError::new_err(format!("internal shape error: {e}")))?;
    // Small results are copied into an array NumPy owns: cheaper than handing NumPy the Rust
    // buffer (an owner object per array), which pays from a few hundred values on.
    Ok(match array.len() < 256 {
        true => PyArrayDyn::from_array(py, &array),
        false => array.into_pyarray(py),
    })
}

/// Rows of equal-length vectors as a `(rows, width)` array.
pub fn matrix<'py, V: AsRef<[f64]>>(
    py: Python<'py>,
    rows: &[V],
    width: usize,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let mut data = Vec::with_capacity(rows.len() * width);
    for r in rows {
        let r = r.as_ref();
        if r.len() != width {
            return Err(PyValueError::new_err(format!(
                "internal shape error: a row of {} values, {width} expected",
                r.len()
            )));
        }
        data.extend_from_slice(r);
    }
    to_array(py, data, &[rows.len()], &[width])
}

/// A 2-D argument as `rows` vectors of `width` values (`what`: what they are).
pub fn rows_of(
    name: &'static str,
    array: &ArrayArg<'_>,
    rows: Option<usize>,
    width: usize,
    what: impl FnOnce() -> String,
) -> PyResult<Vec<nalgebra::DVector<f64>>> {
    let shape = array.shape();
    let ok = shape.len() == 2 && shape[1] == width && rows.is_none_or(|r| shape[0] == r);
    if !ok {
        let expected = match rows {
            Some(r) => format!("({r}, {width})"),
            None => format!("(samples, {width})"),
        };
        return Err(PyValueError::new_err(format!(
            "{name} has shape {shape:?}, expected {expected} ({})",
            what()
        )));
    }
    let arg = StateArg::new(name, array, width, String::new)?;
    Ok((0..shape[0])
        .map(|k| nalgebra::DVector::from_column_slice(arg.state(k)))
        .collect())
}

/// A 1-D argument of `len` finite values.
pub fn vector_of(
    name: &'static str,
    array: &ArrayArg<'_>,
    len: usize,
    what: impl FnOnce() -> String,
) -> PyResult<Vec<f64>> {
    if array.ndim() != 1 {
        return Err(PyValueError::new_err(format!(
            "{name} has shape {:?}, expected ({len},) ({})",
            array.shape(),
            what()
        )));
    }
    let arg = StateArg::new(name, array, len, what)?;
    Ok(arg.state(0).to_vec())
}

/// Per-sample vectors as a `(samples, width)` array.
pub fn per_sample<'py>(
    py: Python<'py>,
    v: &[nalgebra::DVector<f64>],
) -> PyResult<Bound<'py, PyAny>> {
    let width = v.first().map_or(0, nalgebra::DVector::len);
    let slices: Vec<&[f64]> = v.iter().map(|x| x.as_slice()).collect();
    Ok(matrix(py, &slices, width)?.into_any())
}
