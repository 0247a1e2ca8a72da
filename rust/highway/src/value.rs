//! A JSON-like value for highway-env configs (Python `dict`s of numbers, strings, lists, `None`),
//! keeping the insertion order of dict keys as Python does.

/// One config value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    None,
    Bool(bool),
    Int(i64),
    /// A non-negative int beyond `i64` (a PCG64 state word).
    Big(u128),
    Float(f64),
    Str(String),
    List(Vec<Value>),
    Dict(Dict),
}

/// A Python-ordered dict with string keys.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Dict(pub Vec<(String, Value)>);

impl Dict {
    pub fn new() -> Self {
        Self(Vec::new())
    }
    pub fn get(&self, key: &str) -> Option<&Value> {
        self.0.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }
    pub fn contains(&self, key: &str) -> bool {
        self.get(key).is_some()
    }
    /// `d[key] = value`: replaces in place, or appends a new key.
    pub fn set(&mut self, key: &str, value: Value) {
        if let Some(slot) = self.0.iter_mut().find(|(k, _)| k == key) {
            slot.1 = value;
        } else {
            self.0.push((key.to_string(), value));
        }
    }
    /// `dict.update(other)` (shallow).
    pub fn update(&mut self, other: &Dict) {
        for (k, v) in &other.0 {
            self.set(k, v.clone());
        }
    }
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.0.iter().map(|(k, _)| k.as_str())
    }
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Value)> {
        self.0.iter().map(|(k, v)| (k.as_str(), v))
    }
}

impl Value {
    /// A Python number (`int` or `float`, not `bool`) as `f64`.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            _ => None,
        }
    }
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            Value::Int(i) => Some(*i),
            _ => None,
        }
    }
    pub fn as_bool(&self) -> Option<bool> {
        match self {
            Value::Bool(b) => Some(*b),
            _ => None,
        }
    }
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }
    pub fn as_dict(&self) -> Option<&Dict> {
        match self {
            Value::Dict(d) => Some(d),
            _ => None,
        }
    }
    pub fn as_list(&self) -> Option<&[Value]> {
        match self {
            Value::List(l) => Some(l),
            _ => None,
        }
    }
    /// Python truthiness.
    pub fn truthy(&self) -> bool {
        match self {
            Value::None => false,
            Value::Bool(b) => *b,
            Value::Int(i) => *i != 0,
            Value::Big(i) => *i != 0,
            Value::Float(f) => *f != 0.0,
            Value::Str(s) => !s.is_empty(),
            Value::List(l) => !l.is_empty(),
            Value::Dict(d) => !d.0.is_empty(),
        }
    }
    pub fn f(x: f64) -> Value {
        Value::Float(x)
    }
    pub fn s(x: &str) -> Value {
        Value::Str(x.to_string())
    }
}

/// Builds a [`Dict`] from `(key, value)` pairs.
pub fn dict<const N: usize>(items: [(&str, Value); N]) -> Dict {
    Dict(items.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
}
