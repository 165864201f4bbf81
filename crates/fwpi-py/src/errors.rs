//! The exception classes of `fwpi` and the one place where the errors of the Rust crates become
//! Python exceptions ([`to_py_err`]).
//!
//! ```text
//! ValueError
//! └── FwpiError                  every error of fwpi (argument checks, learning, fitting, …)
//!     ├── DataError              .file .line .column: a data file or array with a bad entry
//!     ├── SpecError              .field (learn.policy_iteration.gamma) .file .line .column
//!     ├── FileError              also an OSError: .errno .strerror .filename
//!     │   ├── MissingFileError   also a FileNotFoundError
//!     │   └── FilePermissionError also a PermissionError
//!     └── TooLargeError          also a MemoryError: .bytes (refused before allocating)
//! ```
//!
//! Every class is a `ValueError`, as every error of fwpi was before the hierarchy, so
//! `except ValueError` keeps catching them; the I/O and size errors are also the `OSError` and
//! `MemoryError` subclasses a Python user catches (`except FileNotFoundError`). Their messages
//! are the messages fwpi always gave (the file, then what failed), not OSError's
//! `[Errno 2] …` form. The classes are written in Python (multiple bases and attributes are
//! plain there) and created once, when the extension is imported.

use std::ffi::CStr;

use fwpi::FwpiError;
use pyo3::BoundObject;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyModule};

/// The classes, in Python.
const SOURCE: &CStr = cr#"
class FwpiError(ValueError):
    """The root of fwpi's errors. A ValueError, so that ``except ValueError`` (what fwpi raised
    before it had its own classes) still catches every one."""

    __module__ = "fwpi"


class DataError(FwpiError):
    """A data file or array with a bad entry. ``file``: the file (or what the data came from);
    ``line``: its line (a CSV file's header is line 1) or None; ``column``: a CSV column's name,
    a JSON file's character column (an int), or None."""

    __module__ = "fwpi"

    def __init__(self, message, file=None, line=None, column=None):
        super().__init__(message)
        self.file = file
        self.line = line
        self.column = column


class SpecError(FwpiError):
    """A problem spec that is not valid. ``field``: the path of the field at fault, as in the
    spec (``learn.policy_iteration.gamma``, ``state[0].low``), or None when the fault is not
    one field's; ``file``, ``line``, ``column``: where in a spec file (None for a spec given as
    a dict)."""

    __module__ = "fwpi"

    def __init__(self, message, field=None, file=None, line=None, column=None):
        super().__init__(message)
        self.field = field
        self.file = file
        self.line = line
        self.column = column


class FileError(OSError, FwpiError):
    """Reading or writing a file failed: an OSError (``errno``, None when the failure is a
    check of fwpi's own, ``strerror``, ``filename``) and an FwpiError. ``str()`` is fwpi's
    message: the file, then what failed."""

    __module__ = "fwpi"

    def __init__(self, message, errno=None, strerror=None, filename=None):
        super().__init__(message)
        self.errno = errno
        self.strerror = strerror
        self.filename = filename

    def __str__(self):
        return str(self.args[0]) if self.args else ""

    def __reduce__(self):
        return (type(self), (str(self), self.errno, self.strerror, self.filename))


class MissingFileError(FileError, FileNotFoundError):
    """A file that does not exist (``except FileNotFoundError`` catches it)."""

    __module__ = "fwpi"


class FilePermissionError(FileError, PermissionError):
    """A file that may not be read or written (``except PermissionError`` catches it)."""

    __module__ = "fwpi"


class TooLargeError(FwpiError, MemoryError):
    """A size refused before any work because its arrays would not fit (``except MemoryError``
    catches it). ``bytes``: what they would need, when known."""

    __module__ = "fwpi"

    def __init__(self, message, bytes=None):
        super().__init__(message)
        self.bytes = bytes
"#;

/// The names of the classes, in the order of [`SOURCE`].
pub const NAMES: [&str; 7] = [
    "FwpiError",
    "DataError",
    "SpecError",
    "FileError",
    "MissingFileError",
    "FilePermissionError",
    "TooLargeError",
];

static CLASSES: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

fn classes(py: Python<'_>) -> PyResult<&Bound<'_, PyModule>> {
    CLASSES
        .get_or_try_init(py, || {
            PyModule::from_code(py, SOURCE, c"fwpi/_errors.py", c"fwpi._errors").map(Bound::unbind)
        })
        .map(|m| m.bind(py))
}

/// Adds the classes to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let module = classes(m.py())?;
    for name in NAMES {
        m.add(name, module.getattr(name)?)?;
    }
    Ok(())
}

/// An instance of the class `name` from its message and keyword arguments, as a `PyErr`; an
/// error of the construction itself is returned instead (it cannot happen with these classes).
fn raise(
    py: Python<'_>,
    name: &str,
    message: String,
    kwargs: &[(&str, Option<Py<PyAny>>)],
) -> PyErr {
    let build = || -> PyResult<PyErr> {
        let class = classes(py)?.getattr(name)?;
        let kw = PyDict::new(py);
        for (k, v) in kwargs {
            kw.set_item(k, v)?;
        }
        let value = class.call((message,), Some(&kw))?;
        Ok(PyErr::from_value(value))
    };
    build().unwrap_or_else(|e| e)
}

fn some<'py>(py: Python<'py>, v: impl IntoPyObject<'py>) -> Option<Py<PyAny>> {
    v.into_pyobject(py).ok().map(|b| b.into_any().unbind())
}

/// An `FwpiError` with `message` (arguments that are not what a function takes).
pub fn fwpi_error(message: impl Into<String>) -> PyErr {
    let message = message.into();
    Python::attach(|py| raise(py, "FwpiError", message, &[]))
}

/// Where in a file a spec error is.
#[derive(Debug, Clone, Default)]
pub struct Position {
    /// The file.
    pub file: Option<String>,
    /// Its line (from 1).
    pub line: Option<u64>,
    /// Its column (from 1).
    pub column: Option<u64>,
}

/// A `SpecError` with `message`, the path `field` (None for the whole spec) and where in a file.
pub fn spec_error(message: impl Into<String>, field: Option<String>, at: Position) -> PyErr {
    let message = message.into();
    Python::attach(|py| {
        let kwargs = [
            ("field", field.and_then(|f| some(py, f))),
            ("file", at.file.and_then(|f| some(py, f))),
            ("line", at.line.and_then(|l| some(py, l))),
            ("column", at.column.and_then(|c| some(py, c))),
        ];
        raise(py, "SpecError", message, &kwargs)
    })
}

/// The bytes of the first allocation failure of gp-core in `error`'s chain of sources.
fn allocation_failure(error: &(dyn std::error::Error + 'static)) -> Option<u128> {
    let mut current = Some(error);
    while let Some(e) = current {
        if let Some(fwpi::gp_core::GpError::Allocation { bytes, .. }) =
            e.downcast_ref::<fwpi::gp_core::GpError>()
        {
            return Some(*bytes);
        }
        current = e.source();
    }
    None
}

/// The text of an I/O error without Rust's " (os error N)" (Python's `strerror`).
fn strerror(source: &std::io::Error) -> String {
    let text = source.to_string();
    match source.raw_os_error() {
        Some(code) => text
            .strip_suffix(&format!(" (os error {code})"))
            .map(str::to_string)
            .unwrap_or(text),
        None => text,
    }
}

/// The one mapping of fwpi's errors to Python exceptions: I/O errors to `FileError`s (a
/// missing file a `MissingFileError`, a `FileNotFoundError`), a bad entry of a data file to
/// `DataError` with its file, line and column, a file of JSON that is not what was written to a
/// `DataError` with its line and column, a refused setting to a `SpecError` with the setting's
/// path, a refused size or a failed allocation to
/// `TooLargeError` (a `MemoryError`), everything else to `FwpiError`. The message is always
/// [`fwpi::error_chain`]'s.
pub fn to_py_err(error: &FwpiError) -> PyErr {
    let message = fwpi::error_chain(error);
    Python::attach(|py| match error {
        FwpiError::Io { path, source } => io_error(py, message, path, source),
        FwpiError::Json { path, source } => {
            if source.classify() == serde_json::error::Category::Io {
                let kind = source.io_error_kind().unwrap_or(std::io::ErrorKind::Other);
                return io_error(py, message, path, &std::io::Error::from(kind));
            }
            let known = |n: usize| (n > 0).then_some(n);
            let kwargs = [
                ("file", some(py, path.display().to_string())),
                ("line", known(source.line()).and_then(|l| some(py, l))),
                ("column", known(source.column()).and_then(|c| some(py, c))),
            ];
            raise(py, "DataError", message, &kwargs)
        }
        FwpiError::Data {
            source_name,
            line,
            column,
            ..
        } => {
            let kwargs = [
                ("file", some(py, source_name.clone())),
                ("line", line.and_then(|l| some(py, l))),
                ("column", column.clone().and_then(|c| some(py, c))),
            ];
            raise(py, "DataError", message, &kwargs)
        }
        FwpiError::Setting { path, .. } => {
            spec_error(message, Some(path.clone()), Position::default())
        }
        FwpiError::TooLarge { bytes, .. } => {
            raise(py, "TooLargeError", message, &[("bytes", some(py, *bytes))])
        }
        other => match allocation_failure(other) {
            Some(bytes) => raise(
                py,
                "TooLargeError",
                message,
                &[("bytes", some(py, bytes as f64))],
            ),
            None => raise(py, "FwpiError", message, &[]),
        },
    })
}

fn io_error(
    py: Python<'_>,
    message: String,
    path: &std::path::Path,
    source: &std::io::Error,
) -> PyErr {
    let class = match source.kind() {
        std::io::ErrorKind::NotFound => "MissingFileError",
        std::io::ErrorKind::PermissionDenied => "FilePermissionError",
        _ => "FileError",
    };
    let kwargs = [
        ("errno", source.raw_os_error().and_then(|c| some(py, c))),
        ("strerror", some(py, strerror(source))),
        ("filename", some(py, path.display().to_string())),
    ];
    raise(py, class, message, &kwargs)
}

/// An error of a spec's check ([`fwpi::ProblemSpec::check`]): a `SpecError` (with the field's
/// path where the crate gives it), or, for a size refused or an I/O error, what [`to_py_err`]
/// makes of it. `file` is the spec file, None for a dict.
pub fn check_error(error: &FwpiError, file: Option<&str>) -> PyErr {
    let at = Position {
        file: file.map(str::to_string),
        ..Position::default()
    };
    match error {
        FwpiError::Io { .. }
        | FwpiError::Json { .. }
        | FwpiError::Data { .. }
        | FwpiError::TooLarge { .. } => to_py_err(error),
        other if allocation_failure(other).is_some() => to_py_err(other),
        FwpiError::Setting { path, .. } => {
            spec_error(fwpi::error_chain(error), Some(path.clone()), at)
        }
        other => spec_error(fwpi::error_chain(other), None, at),
    }
}
