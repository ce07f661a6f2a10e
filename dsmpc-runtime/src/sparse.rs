//! A fixed sparsity pattern with value slots, for Clarabel's value-only updates.
//!
//! Entries are declared once (structural zeros included); afterwards only
//! values change, written through the slot returned at declaration.

use clarabel::algebra::CscMatrix;

/// Handle of one declared entry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slot(usize);

/// Collects the (row, column) entries of a matrix.
#[derive(Default)]
pub struct PatternBuilder {
    entries: Vec<(usize, usize)>,
}

impl PatternBuilder {
    pub fn add(&mut self, row: usize, col: usize) -> Slot {
        self.entries.push((row, col));
        Slot(self.entries.len() - 1)
    }

    /// The compressed-column pattern of an `m` x `n` matrix.
    pub fn build(self, m: usize, n: usize) -> Pattern {
        let mut order: Vec<usize> = (0..self.entries.len()).collect();
        order.sort_unstable_by_key(|&i| (self.entries[i].1, self.entries[i].0));
        let mut colptr = vec![0usize; n + 1];
        let mut rowval = Vec::with_capacity(order.len());
        let mut position = vec![0usize; order.len()];
        for (nz, &i) in order.iter().enumerate() {
            let (row, col) = self.entries[i];
            debug_assert!(row < m && col < n, "entry ({row}, {col}) outside {m} x {n}");
            colptr[col + 1] += 1;
            rowval.push(row);
            position[i] = nz;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        debug_assert!(
            order.windows(2).all(|w| self.entries[w[0]] != self.entries[w[1]]),
            "duplicate entry in a sparsity pattern"
        );
        let values = vec![0.0; order.len()];
        Pattern {
            matrix: CscMatrix::new(m, n, colptr, rowval, values),
            position,
        }
    }
}

/// A matrix whose pattern is fixed and whose values are set through slots.
pub struct Pattern {
    pub matrix: CscMatrix<f64>,
    position: Vec<usize>,
}

impl Pattern {
    #[inline]
    pub fn set(&mut self, slot: Slot, value: f64) {
        self.matrix.nzval[self.position[slot.0]] = value;
    }

    /// Where `slot`'s value sits in the matrix's values.
    pub fn position(&self, slot: Slot) -> usize {
        self.position[slot.0]
    }

    #[cfg(test)]
    pub fn values(&self) -> &[f64] {
        &self.matrix.nzval
    }
}

/// y += M x for a symmetric M stored as its upper triangle.
pub fn add_symmetric_product(upper: &CscMatrix<f64>, x: &[f64], y: &mut [f64]) {
    for col in 0..upper.n {
        for k in upper.colptr[col]..upper.colptr[col + 1] {
            let (row, v) = (upper.rowval[k], upper.nzval[k]);
            y[row] += v * x[col];
            if row != col {
                y[col] += v * x[row];
            }
        }
    }
}

/// The rows of a matrix that a mask keeps, as a matrix of their own whose
/// values are gathered from the full one's. Its buffers are reused when the
/// mask changes, so selecting allocates only while they grow.
pub struct RowSubset {
    /// The kept rows' matrix (row i: the i-th kept row).
    pub matrix: CscMatrix<f64>,
    /// The full row of each kept row.
    pub rows: Vec<usize>,
    /// The full matrix's value index of each of `matrix`'s values.
    source: Vec<usize>,
    /// Each full row's row in `matrix` (`usize::MAX`: left out).
    renumber: Vec<usize>,
}

impl Default for RowSubset {
    fn default() -> Self {
        RowSubset {
            matrix: CscMatrix::new(0, 0, vec![0], Vec::new(), Vec::new()),
            rows: Vec::new(),
            source: Vec::new(),
            renumber: Vec::new(),
        }
    }
}

impl RowSubset {
    /// Keeps the rows of `full` where `kept` is true.
    pub fn select(&mut self, full: &CscMatrix<f64>, kept: &[bool]) {
        self.rows.clear();
        self.renumber.clear();
        for (r, &k) in kept.iter().enumerate() {
            self.renumber.push(if k { self.rows.len() } else { usize::MAX });
            if k {
                self.rows.push(r);
            }
        }
        let m = &mut self.matrix;
        (m.m, m.n) = (self.rows.len(), full.n);
        m.colptr.clear();
        m.rowval.clear();
        self.source.clear();
        m.colptr.push(0);
        for col in 0..full.n {
            for k in full.colptr[col]..full.colptr[col + 1] {
                let row = self.renumber[full.rowval[k]];
                if row != usize::MAX {
                    m.rowval.push(row);
                    self.source.push(k);
                }
            }
            m.colptr.push(m.rowval.len());
        }
        m.nzval.resize(self.source.len(), 0.0);
        self.gather(full);
    }

    /// Copies the kept rows' values from `full` (same pattern as at `select`).
    pub fn gather(&mut self, full: &CscMatrix<f64>) {
        for (v, &k) in self.matrix.nzval.iter_mut().zip(&self.source) {
            *v = full.nzval[k];
        }
    }
}

/// y += scale M x.
pub fn add_product(m: &CscMatrix<f64>, x: &[f64], scale: f64, y: &mut [f64]) {
    for (col, &xc) in x.iter().enumerate().take(m.n) {
        let xc = scale * xc;
        for k in m.colptr[col]..m.colptr[col + 1] {
            y[m.rowval[k]] += m.nzval[k] * xc;
        }
    }
}

/// y += M' x.
pub fn add_transpose_product(m: &CscMatrix<f64>, x: &[f64], y: &mut [f64]) {
    for (col, yc) in y.iter_mut().enumerate().take(m.n) {
        *yc += (m.colptr[col]..m.colptr[col + 1])
            .map(|k| m.nzval[k] * x[m.rowval[k]])
            .sum::<f64>();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_address_their_entries_and_zeros_stay_structural() {
        let mut b = PatternBuilder::default();
        let s = [b.add(1, 1), b.add(0, 0), b.add(0, 1)];
        let mut p = b.build(2, 2);
        p.set(s[0], 4.0);
        p.set(s[2], 2.0);
        assert_eq!(p.matrix.colptr, vec![0, 1, 3]);
        assert_eq!(p.matrix.rowval, vec![0, 0, 1]);
        assert_eq!(p.values(), &[0.0, 2.0, 4.0]);
    }

    #[test]
    fn a_row_subset_keeps_the_masked_rows_values_and_follows_updates() {
        // [[1, 0], [2, 3], [0, 4]] without its middle row: [[1, 0], [0, 4]].
        let mut full = CscMatrix::new(3, 2, vec![0, 2, 4], vec![0, 1, 1, 2], vec![1.0, 2.0, 3.0, 4.0]);
        let mut subset = RowSubset::default();
        subset.select(&full, &[true, false, true]);
        assert_eq!((subset.matrix.m, subset.matrix.n), (2, 2));
        assert_eq!(subset.matrix.colptr, vec![0, 1, 2]);
        assert_eq!(subset.matrix.rowval, vec![0, 1]);
        assert_eq!(subset.matrix.nzval, vec![1.0, 4.0]);
        assert_eq!(subset.rows, vec![0, 2]);
        full.nzval[3] = -4.0;
        subset.gather(&full);
        assert_eq!(subset.matrix.nzval, vec![1.0, -4.0]);
        subset.select(&full, &[true, true, true]);
        assert_eq!(subset.matrix.nzval, full.nzval);
    }

    #[test]
    fn products_match_the_dense_matrix() {
        // M = [[1, 2], [2, 3]] stored as its upper triangle; N = [[0, 5], [4, 0]].
        let upper = CscMatrix::new(2, 2, vec![0, 1, 3], vec![0, 0, 1], vec![1.0, 2.0, 3.0]);
        let mut y = vec![1.0, 1.0];
        add_symmetric_product(&upper, &[1.0, -1.0], &mut y);
        assert_eq!(y, vec![0.0, 0.0]);
        let n = CscMatrix::new(2, 2, vec![0, 1, 2], vec![1, 0], vec![4.0, 5.0]);
        let mut y = vec![0.0, 1.0];
        add_product(&n, &[1.0, 2.0], -1.0, &mut y);
        assert_eq!(y, vec![-10.0, -3.0]);
        let mut y = vec![1.0, 0.0];
        add_transpose_product(&n, &[1.0, 2.0], &mut y);
        assert_eq!(y, vec![9.0, 5.0]);
    }
}
