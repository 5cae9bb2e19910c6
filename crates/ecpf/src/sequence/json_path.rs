//! The field path (`cameras[1].fx`) at a byte offset of JSON text, for errors: serde_json gives
//! the line and column, this names the field there.

/// The field path (`cameras[1].fx`) of the innermost JSON value or key at byte `offset`;
/// empty at the top level. Tolerates malformed JSON (it stops where the text does) and
/// stops descending at [`MAX_PATH_DEPTH`], so no nesting can exhaust the stack.
pub(super) fn json_path_at(text: &str, offset: usize) -> String {
    let mut scan = PathScan {
        bytes: text.as_bytes(),
        text,
        pos: 0,
        target: offset,
        best: None,
    };
    scan.value("", 0);
    let path = scan.best.map(|(_, p)| p).unwrap_or_default();
    shortened(&path, 60)
}

/// `text` cut to about `max` characters by leaving out its middle (`cameras[0][0]…[0][0]`).
pub(super) fn shortened(text: &str, max: usize) -> String {
    let chars: Vec<char> = text.chars().collect();
    if chars.len() <= max {
        return text.to_string();
    }
    let head: String = chars[..max / 2].iter().collect();
    let tail: String = chars[chars.len() - max / 2..].iter().collect();
    format!("{head}…{tail}")
}

/// Nesting depth below which [`json_path_at`] reports paths: serde_json refuses deeper JSON
/// (its recursion limit is 128), so no manifest it accepts is deeper.
pub(super) const MAX_PATH_DEPTH: usize = 128;

pub(super) struct PathScan<'a> {
    bytes: &'a [u8],
    text: &'a str,
    pos: usize,
    target: usize,
    best: Option<(usize, String)>,
}

impl PathScan<'_> {
    fn peek(&self) -> Option<u8> {
        self.bytes.get(self.pos).copied()
    }

    fn ws(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.pos += 1;
        }
    }

    fn note(&mut self, start: usize, end: usize, depth: usize, path: &str) {
        let deeper = self.best.as_ref().is_none_or(|(d, _)| depth > *d);
        if start <= self.target && self.target < end && deeper && !path.is_empty() {
            self.best = Some((depth, path.to_string()));
        }
    }

    fn value(&mut self, path: &str, depth: usize) -> bool {
        self.ws();
        if depth > MAX_PATH_DEPTH {
            return false;
        }
        let start = self.pos;
        let ok = match self.peek() {
            Some(b'{') => self.object(path, depth),
            Some(b'[') => self.array(path, depth),
            Some(b'"') => self.string(),
            Some(_) => self.scalar(),
            None => false,
        };
        let end = if ok { self.pos } else { self.bytes.len() + 1 };
        self.note(start, end, depth, path);
        ok
    }

    fn string(&mut self) -> bool {
        self.pos += 1;
        while let Some(b) = self.peek() {
            self.pos += if b == b'\\' { 2 } else { 1 };
            if b == b'"' {
                return true;
            }
        }
        false
    }

    fn scalar(&mut self) -> bool {
        let start = self.pos;
        while let Some(b) = self.peek() {
            if matches!(b, b',' | b'}' | b']' | b':' | b' ' | b'\t' | b'\n' | b'\r') {
                break;
            }
            self.pos += 1;
        }
        self.pos > start
    }

    fn object(&mut self, path: &str, depth: usize) -> bool {
        self.pos += 1;
        self.ws();
        if self.peek() == Some(b'}') {
            self.pos += 1;
            return true;
        }
        loop {
            self.ws();
            if self.peek() != Some(b'"') {
                return false;
            }
            let key_start = self.pos;
            if !self.string() {
                return false;
            }
            let key = self
                .text
                .get(key_start + 1..self.pos - 1)
                .unwrap_or_default();
            let child = if path.is_empty() {
                key.to_string()
            } else {
                format!("{path}.{key}")
            };
            self.note(key_start, self.pos, depth + 1, &child);
            self.ws();
            if self.peek() != Some(b':') {
                return false;
            }
            self.pos += 1;
            if !self.value(&child, depth + 1) {
                return false;
            }
            self.ws();
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(b'}') => {
                    self.pos += 1;
                    return true;
                }
                _ => return false,
            }
        }
    }

    fn array(&mut self, path: &str, depth: usize) -> bool {
        self.pos += 1;
        self.ws();
        if self.peek() == Some(b']') {
            self.pos += 1;
            return true;
        }
        let mut index = 0usize;
        loop {
            if !self.value(&format!("{path}[{index}]"), depth + 1) {
                return false;
            }
            index += 1;
            self.ws();
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(b']') => {
                    self.pos += 1;
                    return true;
                }
                _ => return false,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_paths_point_at_fields() {
        let text = "{\"a\": 1, \"cameras\": [{\"fx\": 2}, {\"fx\": \"q\"}]}";
        let at = text.find("\"q\"").unwrap() + 2;
        assert_eq!(json_path_at(text, at), "cameras[1].fx");
        assert_eq!(json_path_at(text, 2), "a");
    }
}
