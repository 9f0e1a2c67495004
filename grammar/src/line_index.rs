//! Byte offsets to lines and columns, computed only when a diagnostic is shown.

/// The start offset of every line of a source, for turning byte offsets into line and column.
///
/// ```
/// let index = flock_grammar::LineIndex::new("a = 1\nb = 2\n");
/// assert_eq!(index.line_col("a = 1\nb = 2\n", 8), (2, 3));
/// ```
#[derive(Clone, Debug)]
pub struct LineIndex {
    starts: Vec<usize>,
}

impl LineIndex {
    /// Indexes `source`.
    pub fn new(source: &str) -> Self {
        let mut starts = vec![0];
        starts.extend(source.match_indices('\n').map(|(i, _)| i + 1));
        LineIndex { starts }
    }

    /// The 1-based line and 1-based column (in characters) of byte `offset` in `source`.
    pub fn line_col(&self, source: &str, offset: usize) -> (usize, usize) {
        let offset = offset.min(source.len());
        let line = match self.starts.binary_search(&offset) {
            Ok(l) => l,
            Err(l) => l - 1,
        };
        let start = self.starts[line];
        let mut col_end = offset;
        while !source.is_char_boundary(col_end) {
            col_end -= 1;
        }
        (line + 1, source[start..col_end].chars().count() + 1)
    }
}
