//! CSV as one output of the schema: a row type lists its columns once ([`Row::GROUPS`]), and
//! that table alone gives the header, the writer and the reader.
//!
//! A group is one scalar column (`t`) or a vector of run-time width: one column per joint
//! (`q1..qn`), per task coordinate (`x1..xm`) or per estimated parameter (`theta_<name>`). The
//! widths and the parameter names are a run's [`Layout`].

use anyhow::{anyhow, bail, Context, Result};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

/// How many columns a group spans.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Width {
    /// One column named after the group.
    One,
    /// One per joint: `<name>1..<name>n`.
    Dof,
    /// One per task coordinate of a task-space law: `<name>1..<name>m`.
    Task,
    /// One per estimated parameter: `<name><parameter>` (`theta_m1`).
    Theta,
}

/// Which traces have the group: all, those of joint-space laws, those of task-space laws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Space {
    Both,
    Joint,
    Task,
}

/// How a group's values are read from and written to a row.
pub enum Cell<R> {
    /// Shortest text that reads back to the same f64 (`{}`).
    F64(fn(&R) -> f64, fn(&mut R, f64)),
    /// Three decimals (microseconds to the nanosecond).
    Fixed3(fn(&R) -> f64, fn(&mut R, f64)),
    U64(fn(&R) -> u64, fn(&mut R, u64)),
    U32(fn(&R) -> u32, fn(&mut R, u32)),
    Vec(fn(&R) -> &[f64], fn(&mut R) -> &mut Vec<f64>),
}

/// One entry of a column table.
pub struct Group<R: 'static> {
    pub name: &'static str,
    pub width: Width,
    pub space: Space,
    pub cell: Cell<R>,
}

/// A row type with its column table (in file order).
pub trait Row: Default + Sized + 'static {
    const GROUPS: &'static [Group<Self>];
}

/// The run-time widths of a trace: joints, task coordinates (0: a joint-space law) and the
/// names of the estimated parameters (none: a law that estimates nothing).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Layout {
    pub dof: usize,
    pub task: usize,
    pub theta: Vec<String>,
}

impl Layout {
    fn has(&self, s: Space) -> bool {
        match s {
            Space::Both => true,
            Space::Joint => self.task == 0,
            Space::Task => self.task > 0,
        }
    }

    fn width(&self, w: Width) -> usize {
        match w {
            Width::One => 1,
            Width::Dof => self.dof,
            Width::Task => self.task,
            Width::Theta => self.theta.len(),
        }
    }

    /// The groups present in this layout, with their widths.
    fn groups<R: Row>(&self) -> impl Iterator<Item = (&'static Group<R>, usize)> + '_ {
        R::GROUPS
            .iter()
            .filter(|g| self.has(g.space))
            .map(|g| (g, self.width(g.width)))
    }

    /// Every column name, in file order.
    pub fn columns<R: Row>(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (g, n) in self.groups::<R>() {
            match g.width {
                Width::One => out.push(g.name.to_string()),
                Width::Dof | Width::Task => out.extend((1..=n).map(|j| format!("{}{j}", g.name))),
                Width::Theta => out.extend(self.theta.iter().map(|p| format!("{}{p}", g.name))),
            }
        }
        out
    }

    /// The header line, without its newline.
    pub fn header<R: Row>(&self) -> String {
        self.columns::<R>().join(",")
    }

    /// The layout a header line was written with; any other header is an error naming the
    /// first column that differs.
    pub fn from_header<R: Row>(header: &str) -> Result<Self, String> {
        let cols: Vec<&str> = header.split(',').collect();
        let count = |name: &str| {
            (1..)
                .take_while(|j| cols.contains(&format!("{name}{j}").as_str()))
                .count()
        };
        let first = |w: Width| R::GROUPS.iter().find(|g| g.width == w).map(|g| g.name);
        let layout = Layout {
            dof: first(Width::Dof).map_or(0, count),
            task: first(Width::Task).map_or(0, count),
            theta: first(Width::Theta).map_or_else(Vec::new, |p| {
                cols.iter()
                    .filter_map(|c| c.strip_prefix(p).map(String::from))
                    .collect()
            }),
        };
        let want = layout.columns::<R>();
        for (k, w) in want.iter().enumerate() {
            match cols.get(k) {
                Some(c) if c == w => {}
                Some(c) => return Err(format!("column {} ({c}): expected {w}", k + 1)),
                None => return Err(format!("column {}: missing, expected {w}", k + 1)),
            }
        }
        if cols.len() > want.len() {
            return Err(format!(
                "column {} ({}): not a column of this file",
                want.len() + 1,
                cols[want.len()]
            ));
        }
        Ok(layout)
    }

    /// Append one row (and its newline) to `w`.
    pub fn write_row<R: Row>(&self, w: &mut impl Write, row: &R) -> std::io::Result<()> {
        let mut sep = "";
        for (g, n) in self.groups::<R>() {
            match &g.cell {
                Cell::F64(get, _) => write!(w, "{sep}{}", get(row))?,
                Cell::Fixed3(get, _) => write!(w, "{sep}{:.3}", get(row))?,
                Cell::U64(get, _) => write!(w, "{sep}{}", get(row))?,
                Cell::U32(get, _) => write!(w, "{sep}{}", get(row))?,
                Cell::Vec(get, _) => {
                    for x in &get(row)[..n] {
                        write!(w, "{sep}{x}")?;
                        sep = ",";
                    }
                }
            }
            if n > 0 {
                sep = ",";
            }
        }
        writeln!(w)
    }

    /// Parse one line (without its newline) into `row`; the error names the column.
    pub fn parse_row<R: Row>(&self, line: &str, row: &mut R) -> Result<(), String> {
        let v: Vec<&str> = line.split(',').collect();
        // The width from the groups; the column names only for an error (a trace has ~10^5
        // rows: naming every column of every row cost more than parsing it).
        let width: usize = self.groups::<R>().map(|(_, n)| n).sum();
        if v.len() != width {
            return Err(format!("{} columns, the header has {width}", v.len()));
        }
        let mut c = 0;
        let bad = |c: usize, e: &dyn std::fmt::Display| format!("column {}: {e}: {:?}", self.columns::<R>()[c], v[c]);
        for (g, n) in self.groups::<R>() {
            match &g.cell {
                Cell::F64(_, set) | Cell::Fixed3(_, set) => set(row, v[c].parse().map_err(|e| bad(c, &e))?),
                Cell::U64(_, set) => set(row, v[c].parse().map_err(|e| bad(c, &e))?),
                Cell::U32(_, set) => set(row, v[c].parse().map_err(|e| bad(c, &e))?),
                Cell::Vec(_, get) => {
                    let dst = get(row);
                    dst.clear();
                    for (k, cell) in v.iter().enumerate().skip(c).take(n) {
                        dst.push(cell.parse().map_err(|e| bad(k, &e))?);
                    }
                    c += n;
                    continue;
                }
            }
            c += 1;
        }
        Ok(())
    }
}

/// A CSV file of rows of type `R`, read one row at a time (a 10-minute trace is 600 000 rows).
pub struct Reader<R: Row> {
    path: PathBuf,
    lines: std::io::Lines<std::io::BufReader<std::fs::File>>,
    line: usize,
    layout: Layout,
    _row: std::marker::PhantomData<R>,
}

impl<R: Row> Reader<R> {
    pub fn open(path: &Path) -> Result<Self> {
        let f = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
        let mut lines = std::io::BufReader::new(f).lines();
        let header = match lines.next() {
            Some(h) => h.with_context(|| format!("{}:1", path.display()))?,
            None => bail!("{}:1: empty file, expected a header", path.display()),
        };
        let layout = Layout::from_header::<R>(&header).map_err(|e| anyhow!("{}:1: {e}", path.display()))?;
        Ok(Self {
            path: path.to_path_buf(),
            lines,
            line: 1,
            layout,
            _row: std::marker::PhantomData,
        })
    }

    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Every row, in memory.
    pub fn read_all(path: &Path) -> Result<(Layout, Vec<R>)> {
        let r = Self::open(path)?;
        let layout = r.layout.clone();
        Ok((layout, r.collect::<Result<_>>()?))
    }
}

impl<R: Row> Iterator for Reader<R> {
    type Item = Result<R>;
    fn next(&mut self) -> Option<Result<R>> {
        let line = self.lines.next()?;
        self.line += 1;
        let at = |e: &dyn std::fmt::Display| anyhow!("{}:{}: {e}", self.path.display(), self.line);
        Some(line.map_err(|e| at(&e)).and_then(|l| {
            let mut row = R::default();
            self.layout.parse_row(&l, &mut row).map_err(|e| at(&e))?;
            Ok(row)
        }))
    }
}
