//! What the loader itself checks and reports: lines of the file, and the
//! shapes TOML allows but the builder's types do not (ragged matrices).

use super::schema::MatrixSpec;
use super::{Context, Result, ScenarioError};
use dsmpc_runtime::WeightInput;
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

    /// A weight as its diagonal or in full.
    pub(super) fn weight(&self, m: &Spanned<MatrixSpec>, field: &str) -> Result<WeightInput> {
        Ok(match m.get_ref() {
            MatrixSpec::Diagonal(d) => WeightInput::Diagonal(d.clone()),
            MatrixSpec::Full(rows) => WeightInput::Full(self.matrix(&Spanned::new(m.span(), rows.clone()), field)?),
        })
    }

    /// A matrix from its rows, all of one length.
    pub(super) fn matrix(&self, m: &Spanned<Vec<Vec<f64>>>, field: &str) -> Result<DMatrix<f64>> {
        let v = m.get_ref();
        let cols = v.first().map_or(0, Vec::len);
        if v.iter().any(|r| r.len() != cols) {
            let lengths = v.iter().map(Vec::len).collect::<Vec<_>>();
            return self.error(
                m.span(),
                field,
                format!("rows of different lengths: {} rows of lengths {lengths:?}", v.len()),
            );
        }
        Ok(DMatrix::from_fn(v.len(), cols, |i, j| v[i][j]))
    }
}
