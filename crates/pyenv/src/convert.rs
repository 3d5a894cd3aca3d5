//! Python objects into the core's `Deserialize` types, and its `Serialize`
//! types back into Python objects, without text in between. The names,
//! types, defaults and checks are the core's; an error names the path of the
//! offending entry (`reward_weights.tracking`, `scenario[2].rpm`), its value
//! and what the core allows there.

use std::fmt;

use serde::de::value::{MapDeserializer, SeqDeserializer};
use serde::de::{DeserializeOwned, Expected, IntoDeserializer, Unexpected, Visitor};
use serde::{forward_to_deserialize_any, Deserializer, Serialize};
use serde_path_to_error::{Path, Segment};

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::errors::{invalid_input, invalid_type, Value};

/// Nesting deeper than this is refused, so no input recurses without bound
/// (the deepest configuration entry is three levels down).
const MAX_DEPTH: usize = 16;

/// Why a value could not be read: its message, and whether it was of the
/// wrong type or an unknown name (raised as `InvalidTypeError`, a
/// `TypeError` too, at the top level as Python's unexpected keyword).
#[derive(Debug)]
pub(crate) struct ReadError {
    message: String,
    wrong_type: bool,
    unknown_field: bool,
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ReadError {}

impl serde::de::Error for ReadError {
    fn custom<T: fmt::Display>(message: T) -> Self {
        Self { message: message.to_string(), wrong_type: false, unknown_field: false }
    }
    fn invalid_type(unexpected: Unexpected<'_>, expected: &dyn Expected) -> Self {
        let message = serde::de::value::Error::invalid_type(unexpected, expected).to_string();
        Self { message, wrong_type: true, unknown_field: false }
    }
    fn unknown_field(field: &str, expected: &'static [&'static str]) -> Self {
        let message = serde::de::value::Error::unknown_field(field, expected).to_string();
        Self { message, wrong_type: false, unknown_field: true }
    }
}

type DeError = ReadError;

/// A Python value as serde reads it.
#[derive(Debug, Clone)]
pub(crate) enum PyValue {
    Null,
    Bool(bool),
    Int(i64),
    UInt(u64),
    Float(f64),
    Str(String),
    Seq(Vec<PyValue>),
    Map(Vec<(String, PyValue)>),
}

/// `T` from the Python object `object` (a mapping of keyword arguments or
/// a configuration), under the name `what` in error messages.
pub(crate) fn from_python<T: DeserializeOwned>(object: &Bound<'_, PyAny>, what: &str) -> PyResult<T> {
    let value = read(object, &mut String::new(), 0)?;
    serde_path_to_error::deserialize(value).map_err(|error| {
        let field = field_name(error.path());
        let offending = lookup(object, error.path()).map_or(Value::None, Value::Object);
        let message = error.inner().to_string();
        let field = if field.is_empty() { what.to_string() } else { field };
        let unknown_argument = error.inner().unknown_field && error.path().iter().count() == 1;
        let raise = if error.inner().wrong_type || unknown_argument { invalid_type } else { invalid_input };
        raise(&field, offending, &message, format!("{field}: {message}"))
    })
}

/// The Python object (dicts, lists, numbers, strings, None) of `value`.
pub(crate) fn to_python<'py>(py: Python<'py>, value: &impl Serialize) -> PyResult<Bound<'py, PyAny>> {
    let tree = serde_json::to_value(value).map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    tree_to_python(py, &tree)
}

fn tree_to_python<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value as V;
    Ok(match value {
        V::Null => py.None().into_bound(py),
        V::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        V::Number(n) => match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => u.into_pyobject(py)?.into_any(),
            (None, Some(i)) => i.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        V::String(s) => PyString::new(py, s).into_any(),
        V::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(tree_to_python(py, item)?)?;
            }
            list.into_any()
        }
        V::Object(entries) => {
            let dict = PyDict::new(py);
            for (key, item) in entries {
                dict.set_item(key, tree_to_python(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// The field path as the error names it: `a.b[2].c`.
fn field_name(path: &Path) -> String {
    let mut name = String::new();
    for segment in path.iter() {
        match segment {
            Segment::Seq { index } => name.push_str(&format!("[{index}]")),
            Segment::Map { key } | Segment::Enum { variant: key } => {
                if !name.is_empty() {
                    name.push('.');
                }
                name.push_str(key);
            }
            Segment::Unknown => {}
        }
    }
    name
}

/// The entry at `path` in `object`, where it can be found.
fn lookup(object: &Bound<'_, PyAny>, path: &Path) -> Option<Py<PyAny>> {
    let mut current = object.clone();
    for segment in path.iter() {
        current = match segment {
            Segment::Seq { index } => current.get_item(*index).ok()?,
            Segment::Map { key } => current.get_item(key).ok()?,
            Segment::Enum { .. } | Segment::Unknown => continue,
        };
    }
    Some(current.unbind())
}

/// Reads `object` into a [`PyValue`]; `path` names it in errors.
fn read(object: &Bound<'_, PyAny>, path: &mut String, depth: usize) -> PyResult<PyValue> {
    let unsupported = |path: &str, what: String| {
        let field = if path.is_empty() { "arguments" } else { path };
        invalid_type(
            field,
            Value::Object(object.clone().unbind()),
            "None, a bool, a number, a string, a path, a list or a mapping with string keys",
            format!("{field}: {what}"),
        )
    };
    if depth > MAX_DEPTH {
        return Err(unsupported(path, format!("nested deeper than {MAX_DEPTH} levels")));
    }
    if object.is_none() {
        return Ok(PyValue::Null);
    }
    if let Ok(b) = object.cast::<PyBool>() {
        return Ok(PyValue::Bool(b.is_true()));
    }
    if let Ok(int) = object.cast::<PyInt>() {
        return Ok(read_int(int));
    }
    if let Ok(float) = object.cast::<PyFloat>() {
        return Ok(PyValue::Float(float.value()));
    }
    if let Ok(text) = object.cast::<PyString>() {
        return Ok(PyValue::Str(text.to_cow()?.into_owned()));
    }
    if let Ok(dict) = object.cast::<PyDict>() {
        return read_items(dict.items().into_any(), path, depth);
    }
    if let Ok(list) = object.cast::<PyList>() {
        return read_sequence(list.iter(), path, depth);
    }
    if let Ok(tuple) = object.cast::<PyTuple>() {
        return read_sequence(tuple.iter(), path, depth);
    }
    let py = object.py();
    if object.hasattr("__fspath__")? {
        let fspath = py.import("os")?.getattr("fspath")?.call1((object,))?;
        return match fspath.cast::<PyString>() {
            Ok(text) => Ok(PyValue::Str(text.to_cow()?.into_owned())),
            Err(_) => Err(unsupported(path, "a bytes path; pass a str path".into())),
        };
    }
    // NumPy scalars and arrays by their dtype: a bool is a flag, an integer
    // an integer, a float a number; an array is read as its list.
    if let Ok(dtype) = object.getattr("dtype") {
        let kind: String = dtype.getattr("kind")?.extract()?;
        let ndim: usize = object.getattr("ndim")?.extract()?;
        if ndim > 0 {
            let list = object.call_method0("tolist")?;
            return read(&list, path, depth + 1);
        }
        return match kind.as_str() {
            "b" => Ok(PyValue::Bool(object.is_truthy()?)),
            "i" | "u" => {
                let int = object.call_method0("__index__")?;
                Ok(read_int(int.cast::<PyInt>()?))
            }
            "f" => Ok(PyValue::Float(object.extract::<f64>()?)),
            _ => Err(unsupported(path, format!("a NumPy value of dtype kind {kind:?}"))),
        };
    }
    let abc = py.import("collections.abc")?;
    if object.is_instance(&abc.getattr("Mapping")?)? {
        return read_items(object.call_method0("items")?, path, depth);
    }
    if py.import("numbers")?.getattr("Real").and_then(|real| object.is_instance(&real))? {
        return Ok(PyValue::Float(object.extract::<f64>()?));
    }
    if object.is_instance(&abc.getattr("Sequence")?)? && !object.hasattr("decode")? {
        return read_sequence(object.try_iter()?.collect::<PyResult<Vec<_>>>()?.into_iter(), path, depth);
    }
    let type_name = object.get_type().name().map(|n| n.to_string()).unwrap_or_default();
    Err(unsupported(path, format!("unsupported type {type_name}")))
}

/// An integer; one beyond 64 bits as the float it rounds to (+-inf beyond
/// float's range), so that a number field refuses it by its range.
fn read_int(int: &Bound<'_, PyInt>) -> PyValue {
    let beyond = || {
        let negative = int.lt(0).unwrap_or(false);
        PyValue::Float(int.extract::<f64>().unwrap_or(if negative { f64::NEG_INFINITY } else { f64::INFINITY }))
    };
    int.extract::<i64>()
        .map(PyValue::Int)
        .or_else(|_| int.extract::<u64>().map(PyValue::UInt))
        .unwrap_or_else(|_| beyond())
}

fn read_items(items: Bound<'_, PyAny>, path: &mut String, depth: usize) -> PyResult<PyValue> {
    let mut entries = Vec::new();
    for item in items.try_iter()? {
        let (key, value): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item?.extract()?;
        let Ok(key) = key.cast::<PyString>().map(|k| k.to_string()) else {
            let field = if path.is_empty() { "arguments".to_string() } else { path.clone() };
            return Err(invalid_type(
                &field,
                Value::Object(key.clone().unbind()),
                "string keys",
                format!("{field}: keys must be strings, got {}", key.repr()?),
            ));
        };
        let length = path.len();
        if !path.is_empty() {
            path.push('.');
        }
        path.push_str(&key);
        let value = read(&value, path, depth + 1)?;
        path.truncate(length);
        entries.push((key, value));
    }
    Ok(PyValue::Map(entries))
}

fn read_sequence<'py>(
    items: impl Iterator<Item = Bound<'py, PyAny>>,
    path: &mut String,
    depth: usize,
) -> PyResult<PyValue> {
    let mut values = Vec::new();
    for (index, item) in items.enumerate() {
        let length = path.len();
        path.push_str(&format!("[{index}]"));
        values.push(read(&item, path, depth + 1)?);
        path.truncate(length);
    }
    Ok(PyValue::Seq(values))
}

impl<'de> Deserializer<'de> for PyValue {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self {
            Self::Null => visitor.visit_unit(),
            Self::Bool(b) => visitor.visit_bool(b),
            Self::Int(i) => visitor.visit_i64(i),
            Self::UInt(u) => visitor.visit_u64(u),
            Self::Float(f) => visitor.visit_f64(f),
            Self::Str(s) => visitor.visit_string(s),
            Self::Seq(items) => visitor.visit_seq(SeqDeserializer::new(items.into_iter())),
            Self::Map(entries) => visitor.visit_map(MapDeserializer::new(entries.into_iter())),
        }
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self {
            Self::Null => visitor.visit_none(),
            other => visitor.visit_some(other),
        }
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        match self {
            Self::Str(s) => visitor.visit_enum(s.into_deserializer()),
            other => other.deserialize_any(visitor),
        }
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _name: &'static str, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_newtype_struct(self)
    }

    forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf unit unit_struct seq
        tuple tuple_struct map struct identifier ignored_any
    }
}

impl<'de> IntoDeserializer<'de, DeError> for PyValue {
    type Deserializer = Self;
    fn into_deserializer(self) -> Self {
        self
    }
}
