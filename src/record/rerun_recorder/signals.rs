//! The time series: every trace column a scalar series at `signals/<column>` on the
//! [`TIMELINE`], the grades also in percent, sent in columns of [`BATCH_ROWS`] rows.

use rerun::{Scalars, SeriesLines, TimeColumn};

use super::{RecordRow, RerunRecorder, BATCH_ROWS, TIMELINE};

/// The trace columns that are also recorded in percent (`100 tan(angle)`), and the
/// series they become.
const PERCENT_GRADES: [(&str, &str); 2] = [("grade_rad", "grade_pct"), ("grade_est_rad", "grade_est_pct")];

/// The unit of the trace column `name`, from its suffix (`_mps` is m/s), for its series' name.
fn units(name: &str) -> &'static str {
    let suffixes = [
        ("_pct", "%"),
        ("_mps2", "m/s^2"),
        ("_mps", "m/s"),
        ("_radps", "rad/s"),
        ("_rad", "rad"),
        ("_nm", "N m"),
        ("_n", "N"),
        ("_m", "m"),
        ("_s", "s"),
    ];
    for (suffix, unit) in suffixes {
        if name.ends_with(suffix) || name.contains(&format!("{suffix}_")) {
            return unit;
        }
    }
    "1"
}

impl RerunRecorder {
    /// At the first row: the series' names (the trace's columns, then the grades in
    /// percent), their columns, and each series' style.
    pub(super) fn start_signals(&mut self, row: &RecordRow) {
        self.names = row.names.to_vec();
        for (source, series) in PERCENT_GRADES {
            if let Some(i) = row.names.iter().position(|n| n == source) {
                self.percent_sources.push(i);
                self.names.push(series.to_owned());
            }
        }
        self.v_column = row.names.iter().position(|n| n == "v_mps");
        self.columns = vec![Vec::with_capacity(BATCH_ROWS); self.names.len()];
        for name in &self.names {
            let style = SeriesLines::new().with_names([format!("{name} [{}]", units(name))]);
            let _ = self.rec.log_static(self.path(&format!("signals/{name}")), &style);
        }
    }

    /// Adds `row`'s values to the columns, and sends them when a batch is full.
    pub(super) fn push_signals(&mut self, row: &RecordRow) {
        self.times.push(row.t_s);
        let traced = self.columns.len() - self.percent_sources.len();
        let (trace_columns, percent_columns) = self.columns.split_at_mut(traced);
        for (col, &v) in trace_columns.iter_mut().zip(row.values) {
            col.push(v);
        }
        for (col, &source) in percent_columns.iter_mut().zip(&self.percent_sources) {
            col.push(100.0 * row.values.get(source).map_or(f64::NAN, |a| a.tan()));
        }
        if let Some(&v) = self.v_column.and_then(|i| row.values.get(i)) {
            self.last_v_mps = v;
        }
        if self.times.len() >= BATCH_ROWS {
            self.flush_columns();
        }
    }

    /// Sends the columns gathered so far.
    pub(super) fn flush_columns(&mut self) {
        if self.times.is_empty() {
            return;
        }
        for (name, values) in self.names.iter().zip(&mut self.columns) {
            let times = TimeColumn::new_duration_secs(TIMELINE, self.times.iter().copied());
            if let Ok(cols) = Scalars::new(values.drain(..)).columns_of_unit_batches() {
                let _ = self
                    .rec
                    .send_columns(format!("{}signals/{name}", self.prefix), [times], cols);
            }
        }
        self.times.clear();
    }
}
