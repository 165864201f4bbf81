//! Reading input of bounded size: a file larger than its content can need, or a line longer
//! than a row can be (`/dev/zero` is one endless line), is refused while it is read, instead of
//! being read into memory whole.

use std::io::Read;

/// A data file larger than this is refused (a million rows of twenty numbers take about 400 MB).
pub const MAX_DATA_BYTES: u64 = 4 << 30;

/// A data row longer than this is refused (a row of a thousand numbers takes under 30 kB).
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// A reader that fails (`InvalidData`) past `max_bytes` in all or past `max_line` bytes without
/// a newline, so that a parser reading from it never buffers more than that.
pub(crate) struct Bounded<R> {
    inner: R,
    max_bytes: u64,
    max_line: usize,
    read: u64,
    line: usize,
    lines: u64,
}

impl<R: Read> Bounded<R> {
    pub(crate) fn new(inner: R, max_bytes: u64, max_line: usize) -> Self {
        Self {
            inner,
            max_bytes,
            max_line,
            read: 0,
            line: 0,
            lines: 1,
        }
    }
}

impl<R: Read> Read for Bounded<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.read += n as u64;
        if self.read > self.max_bytes {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!(
                    "the input is larger than {} bytes, more than its rows can need",
                    self.max_bytes
                ),
            ));
        }
        for &b in &buf[..n] {
            if b == b'\n' {
                self.line = 0;
                self.lines += 1;
            } else {
                self.line += 1;
                if self.line > self.max_line {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::InvalidData,
                        format!(
                            "line {} is longer than {} bytes, more than a row can need",
                            self.lines, self.max_line
                        ),
                    ));
                }
            }
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endless_line_and_an_endless_file_are_refused() {
        let mut out = Vec::new();
        let err = Bounded::new(std::io::repeat(0), u64::MAX, 1000)
            .read_to_end(&mut out)
            .unwrap_err();
        assert!(
            err.to_string().contains("line 1 is longer than 1000 bytes"),
            "{err}"
        );
        let lines = std::io::repeat(b'\n');
        let err = Bounded::new(lines, 10_000, 1000)
            .read_to_end(&mut Vec::new())
            .unwrap_err();
        assert!(err.to_string().contains("larger than 10000 bytes"), "{err}");
        let mut ok = Vec::new();
        Bounded::new(b"a,b\n1,2\n".as_slice(), 100, 10)
            .read_to_end(&mut ok)
            .unwrap();
        assert_eq!(ok, b"a,b\n1,2\n");
    }
}
