//! The checks every part of the builder shares: a result that says where,
//! named values and named parameters, each complete and finite.

use super::error::{Place, ProblemError};

/// What a check gives: the value, or what is wrong where.
pub type Result<T, E = ProblemError> = std::result::Result<T, E>;

/// Named parameter values, e.g. `&[("delta", 0.1), ("a", -3.0)]` or a
/// declaration's `Params { .. }.named()`.
pub type Named<'a> = &'a [(&'a str, f64)];

/// Named parameter values as a builder stores them.
pub type Parameters = Vec<(String, f64)>;

/// Named values as the builder stores them.
pub fn owned(values: Named) -> Parameters {
    values.iter().map(|(k, v)| (k.to_string(), *v)).collect()
}

/// `Err` of `message` at `place`.
pub fn error<T>(place: Place, message: impl Into<String>) -> Result<T> {
    Err(ProblemError {
        place,
        message: message.into(),
    })
}

/// `values` (one per name), each finite or, with `infinite`, possibly
/// infinite (a state bound that is absent).
pub fn values(place: Place, values: &[f64], names: &[&str], infinite: bool) -> Result<Vec<f64>> {
    if values.len() != names.len() {
        return error(
            place,
            format!(
                "expected {} values ({}), found {}",
                names.len(),
                names.join(", "),
                values.len()
            ),
        );
    }
    let bad = |x: &f64| x.is_nan() || (!infinite && x.is_infinite());
    if let Some((i, x)) = values.iter().enumerate().find(|(_, x)| bad(x)) {
        let expected = if infinite {
            "a number (or inf: no bound)"
        } else {
            "finite"
        };
        return error(
            place,
            format!("value {} ({}) must be {expected}, found {x}", i + 1, names[i]),
        );
    }
    Ok(values.to_vec())
}

/// Named `given` parameters in the declaration's order: none unknown, none
/// missing, all finite. `what` names the declaration ("model `unicycle`").
pub fn parameters(place: Place, given: &[(String, f64)], names: &[&str], what: &str) -> Result<Vec<f64>> {
    if let Some((unknown, _)) = given.iter().find(|(k, _)| !names.contains(&k.as_str())) {
        return error(
            place,
            format!(
                "unknown parameter `{unknown}` of {what} (parameters: {})",
                names.join(", ")
            ),
        );
    }
    names
        .iter()
        .map(|&n| match given.iter().rev().find(|(k, _)| k == n) {
            Some((_, v)) if v.is_finite() => Ok(*v),
            Some((_, v)) => error(place.clone(), format!("`{n}` must be finite, found {v}")),
            None => error(place.clone(), format!("missing parameter `{n}` of {what}")),
        })
        .collect()
}
