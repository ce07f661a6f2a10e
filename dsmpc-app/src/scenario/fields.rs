//! Field validators of the scenario loader: finite numbers, vectors with one
//! value per name, weight matrices; each error names the file, line and field.

use super::schema::MatrixSpec;
use super::{Context, Result, ScenarioError};
use dsmpc_runtime::Weight;
use nalgebra::DMatrix;
use toml::Spanned;

impl Context<'_> {
    pub(super) fn line(&self, offset: usize) -> usize {
        self.text[..offset.min(self.text.len())].matches('\n').count() + 1
    }

    pub(super) fn error<T>(
        &self,
        span: std::ops::Range<usize>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Result<T> {
        Err(ScenarioError {
            file: self.file.into(),
            line: self.line(span.start),
            field: field.into(),
            message: message.into(),
        })
    }

    pub(super) fn finite(&self, v: &Spanned<f64>, field: &str) -> Result<f64> {
        if v.get_ref().is_finite() {
            Ok(*v.get_ref())
        } else {
            self.error(
                v.span(),
                field,
                format!("must be a finite number, found {}", v.get_ref()),
            )
        }
    }

    /// A vector with one finite value per name.
    pub(super) fn vector(&self, v: &Spanned<Vec<f64>>, field: &str, names: &[&str]) -> Result<Vec<f64>> {
        self.values(v, field, names, false)
    }

    /// State bounds: a side may be `inf` (`-inf` below), a state without
    /// that bound, which then costs its programs no constraint row.
    pub(super) fn state_bound(&self, v: &Spanned<Vec<f64>>, field: &str, names: &[&str]) -> Result<Vec<f64>> {
        self.values(v, field, names, true)
    }

    pub(super) fn values(
        &self,
        v: &Spanned<Vec<f64>>,
        field: &str,
        names: &[&str],
        infinite: bool,
    ) -> Result<Vec<f64>> {
        let values = v.get_ref();
        if values.len() != names.len() {
            return self.error(
                v.span(),
                field,
                format!(
                    "expected {} values ({}), found {}",
                    names.len(),
                    names.join(", "),
                    values.len()
                ),
            );
        }
        if let Some((i, x)) = values
            .iter()
            .enumerate()
            .find(|(_, x)| x.is_nan() || (!infinite && x.is_infinite()))
        {
            let expected = if infinite {
                "a number (or inf: no bound)"
            } else {
                "finite"
            };
            return self.error(
                v.span(),
                field,
                format!("value {} ({}) must be {expected}, found {x}", i + 1, names[i]),
            );
        }
        Ok(values.clone())
    }

    /// A positive definite weight matrix, given as its diagonal or in full.
    pub(super) fn weight(&self, m: &Spanned<MatrixSpec>, field: &str, names: &[&str]) -> Result<Weight> {
        let n = names.len();
        let matrix = match m.get_ref() {
            MatrixSpec::Diagonal(d) => {
                let d = self.vector(&Spanned::new(m.span(), d.clone()), field, names)?;
                DMatrix::from_diagonal(&nalgebra::DVector::from_vec(d))
            }
            MatrixSpec::Full(rows) => self.matrix(&Spanned::new(m.span(), rows.clone()), field, n, n)?,
        };
        if (&matrix - matrix.transpose()).amax() > 1e-12 * (1.0 + matrix.amax()) {
            return self.error(m.span(), field, "must be symmetric");
        }
        Weight::new(matrix).or_else(|_| self.error(m.span(), field, "must be positive definite"))
    }

    pub(super) fn matrix(
        &self,
        m: &Spanned<Vec<Vec<f64>>>,
        field: &str,
        rows: usize,
        cols: usize,
    ) -> Result<DMatrix<f64>> {
        let v = m.get_ref();
        if v.len() != rows || v.iter().any(|r| r.len() != cols) {
            let found = format!(
                "{} rows of lengths {:?}",
                v.len(),
                v.iter().map(Vec::len).collect::<Vec<_>>()
            );
            return self.error(
                m.span(),
                field,
                format!("expected a {rows} x {cols} matrix, found {found}"),
            );
        }
        if v.iter().flatten().any(|x| !x.is_finite()) {
            return self.error(m.span(), field, "every entry must be finite");
        }
        Ok(DMatrix::from_fn(rows, cols, |i, j| v[i][j]))
    }
}
