//! The per-trial table in the paper's columns (Tables 2 and 4).

use serde::{Deserialize, Serialize};

/// One row of the learning table (the paper's Table 2 / Table 4 columns).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableRow {
    /// Trial number.
    pub step: u32,
    /// Switch pairs `(s1, s2, ds, eps)`, one per segment.
    pub pairs: Vec<(f64, f64, f64, f64)>,
    /// `sdot` at the first switch.
    pub sdot: f64,
    /// Final error.
    pub delta: f64,
    /// Contact flag.
    pub contact: bool,
    /// Trial time, s.
    pub time_s: f64,
    /// The paper's law after a split: the split point `s_c` and the speed floor `v_b`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<(f64, f64)>,
    /// Percent above the reference optimum.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap_percent: Option<f64>,
    /// A failed trial: how it ended (`stalled`, `off the path`, `no sample`, ...); its time is
    /// the motion so far, not a trial time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failed: Option<String>,
}

/// The per-trial table in the paper's columns, one block of `s1 s2 ds eps` per switch pair
/// (Table 4 for the multi-switch case), then `sdot`, `delta`, contact and `t`, and, when any
/// row has them, the split point and speed floor (`sc`, `vb`) and the percent above the
/// optimum (`gap %`). A failed trial's row ends in `FAILED (<how it ended>)`, with no percent.
///
/// After a split (the paper's law, section 4) block a is `sad` (the switch), `land` (where the
/// deceleration reached the floor), `cruise` (on the floor, up to `sc`) and the bracket of the
/// bisection; block b is segment b's single-switch pair.
pub fn format_table(rows: &[TableRow]) -> String {
    let cols = Columns {
        blocks: rows.iter().map(|r| r.pairs.len()).max().unwrap_or(1).max(1),
        with_split: rows.iter().any(|r| r.split.is_some()),
        with_gap: rows.iter().any(|r| r.gap_percent.is_some()),
    };
    let mut out = String::from("step");
    push_header(&mut out, cols);
    for r in rows {
        push_row(&mut out, r, cols);
    }
    out
}

/// The columns of a table: its number of switch-pair blocks, and whether it has the split
/// and the gap columns.
#[derive(Debug, Clone, Copy)]
struct Columns {
    blocks: usize,
    with_split: bool,
    with_gap: bool,
}

/// Appends the header line's columns after `step`, and its newline.
fn push_header(out: &mut String, cols: Columns) {
    let blocks = cols.blocks;
    for b in 0..blocks {
        let tag = if blocks > 1 {
            ["a", "b", "c", "d", "e", "f"]
                .get(b)
                .copied()
                .unwrap_or("x")
        } else {
            ""
        };
        *out += &format!(
            "  {:>7} {:>7} {:>7} {:>7}",
            format!("s{tag}1"),
            format!("s{tag}2"),
            format!("ds{tag}"),
            "eps"
        );
    }
    *out += &format!(
        "  {:>8} {:>8} {:>7} {:>8}",
        "sdot", "delta", "contact", "t [s]"
    );
    if cols.with_split {
        *out += &format!("  {:>7} {:>7}", "sc", "vb");
    }
    if cols.with_gap {
        *out += &format!("  {:>8}", "gap %");
    }
    out.push('\n');
}

/// Appends the line of trial `r`.
fn push_row(out: &mut String, r: &TableRow, cols: Columns) {
    *out += &format!("{:4}", r.step);
    for b in 0..cols.blocks {
        match r.pairs.get(b) {
            Some((s1, s2, ds, eps)) => *out += &format!("  {s1:7.4} {s2:7.4} {ds:7.4} {eps:7.4}"),
            None => *out += &format!("  {:>7} {:>7} {:>7} {:>7}", "-", "-", "-", "-"),
        }
    }
    *out += &format!(
        "  {:8.4} {:+8.4} {:>7} {:8.4}",
        r.sdot,
        r.delta,
        if r.contact { 1 } else { 0 },
        r.time_s
    );
    if cols.with_split {
        match r.split {
            Some((sc, vb)) => *out += &format!("  {sc:7.4} {vb:7.4}"),
            None => *out += &format!("  {:>7} {:>7}", "-", "-"),
        }
    }
    if cols.with_gap {
        match r.gap_percent {
            Some(g) if r.failed.is_none() => *out += &format!("  {g:+8.3}"),
            _ => *out += &format!("  {:>8}", "-"),
        }
    }
    if let Some(how) = &r.failed {
        *out += &format!("  FAILED ({how})");
    }
    out.push('\n');
}
