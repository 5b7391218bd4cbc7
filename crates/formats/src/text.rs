//! Line and field scanning over raw bytes, shared by the text formats (SWC, peer `.txt`).
//!
//! One pass over the buffer, no per-line allocation: [`Cursor::field`] hands out whitespace-
//! separated fields of the current line as sub-slices and stops at the line end or a `#`;
//! [`Cursor::next_line`] skips whatever is left of the line (extra columns, comments) with
//! `memchr`. A byte-class table keeps the per-byte work of the field scan to one load and one
//! compare. `\r` counts as blank, so CRLF files need no special case.

/// Byte classes for the field scanner.
const FIELD: u8 = 0;
const BLANK: u8 = 1;
const STOP: u8 = 2; // '\n' or '#': the fields of this line end here

const CLASS: [u8; 256] = {
    let mut t = [FIELD; 256];
    t[b' ' as usize] = BLANK;
    t[b'\t' as usize] = BLANK;
    t[b'\r' as usize] = BLANK;
    t[0x0b] = BLANK; // vertical tab
    t[0x0c] = BLANK; // form feed
    t[b'\n' as usize] = STOP;
    t[b'#' as usize] = STOP;
    t
};

/// A position in a text buffer, with the 1-based number of the line it is on.
pub(crate) struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Cursor<'a> {
    /// A cursor at the start of line 1.
    pub(crate) fn new(buf: &'a [u8]) -> Self {
        Cursor {
            buf,
            pos: 0,
            line: 1,
        }
    }

    /// 1-based number of the current line.
    #[inline]
    pub(crate) fn line(&self) -> usize {
        self.line
    }

    /// The byte the cursor is at.
    #[inline]
    pub(crate) fn pos(&self) -> usize {
        self.pos
    }

    /// True once the whole buffer has been consumed.
    #[inline]
    pub(crate) fn at_end(&self) -> bool {
        self.pos >= self.buf.len()
    }

    /// The next field of the current line, or `None` at the end of the line, at a `#`, or at
    /// the end of the buffer. Does not move past the line end.
    #[inline]
    pub(crate) fn field(&mut self) -> Option<&'a [u8]> {
        let buf = self.buf;
        let mut i = self.pos;
        while i < buf.len() && CLASS[buf[i] as usize] == BLANK {
            i += 1;
        }
        if i >= buf.len() || CLASS[buf[i] as usize] == STOP {
            self.pos = i;
            return None;
        }
        let start = i;
        while i < buf.len() && CLASS[buf[i] as usize] == FIELD {
            i += 1;
        }
        self.pos = i;
        Some(&buf[start..i])
    }

    /// Skips the rest of the current line, newline included.
    #[inline]
    pub(crate) fn next_line(&mut self) {
        match memchr::memchr(b'\n', &self.buf[self.pos.min(self.buf.len())..]) {
            Some(k) => {
                self.pos += k + 1;
                self.line += 1;
            }
            None => self.pos = self.buf.len(),
        }
    }
}

/// Old Mac OS files end lines with a lone `\r`. The field scanner treats `\r` as blank, which
/// would read such a file as one long line and silently keep only its first sample, so the
/// text parsers reject it up front. Only a file with no `\n` at all pays for the second scan.
pub(crate) fn cr_only(buf: &[u8]) -> bool {
    memchr::memchr(b'\n', buf).is_none() && memchr::memchr(b'\r', buf).is_some()
}

/// The text parsers' error for a file whose lines end in a lone CR ([`cr_only`]).
pub(crate) fn lone_cr(name: &str, buf: &[u8]) -> Result<(), crate::FormatError> {
    if cr_only(buf) {
        let msg = "lines end in a lone CR (old Mac OS); convert the file to LF or CRLF";
        return Err(crate::FormatError::syntax(name, 1, msg.into()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(s: &str) -> Vec<(usize, Vec<String>)> {
        let mut c = Cursor::new(s.as_bytes());
        let mut out = Vec::new();
        while !c.at_end() {
            let mut f = Vec::new();
            while let Some(t) = c.field() {
                f.push(String::from_utf8(t.to_vec()).unwrap());
            }
            out.push((c.line(), f));
            c.next_line();
        }
        out
    }

    #[test]
    fn splits_fields_and_lines() {
        let got = lines("a b\r\n  \n# c d\n e\tf#g h\nlast");
        let want: Vec<(usize, Vec<&str>)> = vec![
            (1, vec!["a", "b"]),
            (2, vec![]),
            (3, vec![]),
            (4, vec!["e", "f"]),
            (5, vec!["last"]),
        ];
        let want: Vec<(usize, Vec<String>)> = want
            .into_iter()
            .map(|(l, v)| (l, v.into_iter().map(String::from).collect()))
            .collect();
        assert_eq!(got, want);
    }

    #[test]
    fn detects_cr_only() {
        assert!(cr_only(b"1 2\r3 4\r"));
        assert!(!cr_only(b"1 2\r\n3 4\r\n"));
        assert!(!cr_only(b"1 2"));
    }
}
