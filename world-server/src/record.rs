//! Recording the telemetry stream to a file (`ikt run --record`): the
//! barrier says what to record, this writes it.

/// A recording of the telemetry stream: one JSON object per line, every
/// `telemetry_every` ticks (10 when telemetry is otherwise off). Bounded: past
/// `RECORD_CAP` bytes the stride doubles, so a long run thins out instead of
/// growing without end; the last frame is always kept.
pub const RECORD_CAP: u64 = 64 * 1024 * 1024;

pub(crate) struct Recorder {
    path: std::path::PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    bytes: u64,
    frames: u64,
    stride: u64,
}

impl Recorder {
    pub(crate) fn open(path: &std::path::Path) -> std::io::Result<Recorder> {
        if let Some(d) = path.parent() {
            std::fs::create_dir_all(d)?;
        }
        let tmp = path.with_extension("jsonl.tmp");
        let f = std::fs::File::create(&tmp)?;
        Ok(Recorder { path: path.to_path_buf(), out: std::io::BufWriter::new(f), bytes: 0, frames: 0, stride: 1 })
    }

    pub(crate) fn frame(&mut self, json: &[u8], last: bool) {
        use std::io::Write;
        self.frames += 1;
        if !last && !self.frames.is_multiple_of(self.stride) {
            return;
        }
        if self.out.write_all(json).and_then(|_| self.out.write_all(b"\n")).is_ok() {
            self.bytes += json.len() as u64 + 1;
            if self.bytes > RECORD_CAP * self.stride {
                self.stride *= 2;
            }
        }
    }

    pub(crate) fn close(mut self) {
        use std::io::Write;
        let tmp = self.path.with_extension("jsonl.tmp");
        if self.out.flush().is_ok() {
            let _ = std::fs::rename(tmp, &self.path);
        }
    }
}
