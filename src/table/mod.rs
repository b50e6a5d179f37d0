//! Plain-text tables for the terminal: each column padded to its widest
//! cell, counted in characters. Padding is done by hand, not with format
//! widths, which cap at 65 535 and would panic on a longer cell. An
//! answer's table as data is a record batch (`batch`).

pub mod batch;

/// `rows` as lines, two spaces between columns; the columns in `left` are
/// aligned left (text), the others right (numbers). Each line is `indent`ed.
pub fn aligned(rows: &[Vec<String>], left: &[usize], indent: &str) -> String {
    let columns = rows.iter().map(Vec::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..columns)
        .map(|c| {
            rows.iter()
                .filter_map(|r| r.get(c))
                .map(|v| v.chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for row in rows {
        let mut line = String::from(indent);
        for (c, v) in row.iter().enumerate() {
            if c > 0 {
                line += "  ";
            }
            let pad = " ".repeat(widths[c] - v.chars().count());
            if left.contains(&c) {
                line += v;
                line += &pad;
            } else {
                line += &pad;
                line += v;
            }
        }
        out += line.trim_end();
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_line_up_and_long_cells_do_not_panic() {
        let rows = vec![
            vec!["a".to_string(), "1".into()],
            vec!["long".to_string(), "100".into()],
        ];
        assert_eq!(aligned(&rows, &[0], "  "), "  a       1\n  long  100\n");
        let huge = vec![vec!["x".repeat(70_000), "1".into()]];
        assert_eq!(aligned(&huge, &[0], "").len(), 70_004);
    }
}
