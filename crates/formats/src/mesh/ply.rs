//! Stanford PLY: `format ascii 1.0`, `binary_little_endian 1.0` and `binary_big_endian 1.0`.
//!
//! The `vertex` element gives `x y z` (any numeric type) and, where present, `red green blue`
//! (`uchar` 0..255, or a float type 0..1); the `face` element gives a list property
//! `vertex_indices` (or `vertex_index`). Other properties and elements are read past (their
//! sizes keep a binary file in step) and ignored. Before an element's rows are read, their
//! smallest possible size times their count is checked against the bytes left.

use crate::bytes::{arr, Endian};
use crate::mesh::{line_of, truncated, unit_to_u8, Builder, MeshData};
use crate::number::parse_f32;
use crate::{ErrorKind, FormatError, Location};

#[derive(Clone, Copy, PartialEq, Debug)]
enum Ty {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Ty {
    fn parse(t: &[u8]) -> Option<Ty> {
        Some(match t {
            b"char" | b"int8" => Ty::I8,
            b"uchar" | b"uint8" => Ty::U8,
            b"short" | b"int16" => Ty::I16,
            b"ushort" | b"uint16" => Ty::U16,
            b"int" | b"int32" => Ty::I32,
            b"uint" | b"uint32" => Ty::U32,
            b"float" | b"float32" => Ty::F32,
            b"double" | b"float64" => Ty::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Ty::I8 | Ty::U8 => 1,
            Ty::I16 | Ty::U16 => 2,
            Ty::I32 | Ty::U32 | Ty::F32 => 4,
            Ty::F64 => 8,
        }
    }
    fn is_float(self) -> bool {
        matches!(self, Ty::F32 | Ty::F64)
    }
}

struct Property {
    name: Vec<u8>,
    /// `Some(count type)` for a list.
    list: Option<Ty>,
    ty: Ty,
}

struct Element {
    name: Vec<u8>,
    count: usize,
    props: Vec<Property>,
    line: usize,
}

#[derive(Clone, Copy, PartialEq)]
enum Encoding {
    Ascii,
    Binary(Endian),
}

struct Body<'a> {
    b: &'a [u8],
    pos: usize,
    name: &'a str,
    enc: Encoding,
}

impl Body<'_> {
    fn err(&self, at: usize, msg: String) -> FormatError {
        let loc = match self.enc {
            Encoding::Ascii => Location::Line(line_of(self.b, at)),
            Encoding::Binary(_) => Location::Offset(at as u64),
        };
        FormatError::new(self.name, loc, ErrorKind::Syntax(msg))
    }

    /// One value of type `ty`, as f64 (exact for every PLY type).
    fn value(&mut self, ty: Ty) -> Result<f64, FormatError> {
        match self.enc {
            Encoding::Binary(e) => {
                let at = self.pos;
                if at + ty.size() > self.b.len() {
                    return Err(truncated(self.name, at, ty.size() as u64, self.b.len()));
                }
                self.pos += ty.size();
                let b = self.b;
                Ok(match ty {
                    Ty::I8 => f64::from(b[at] as i8),
                    Ty::U8 => f64::from(b[at]),
                    Ty::I16 => f64::from(e.i16(arr(b, at))),
                    Ty::U16 => f64::from(e.i16(arr(b, at)) as u16),
                    Ty::I32 => f64::from(e.i32(arr(b, at))),
                    Ty::U32 => f64::from(e.u32(arr(b, at))),
                    Ty::F32 => f64::from(e.f32(arr(b, at))),
                    Ty::F64 => f64::from_bits(e.u64(arr(b, at))),
                })
            }
            Encoding::Ascii => {
                let b = self.b;
                let mut i = self.pos;
                while i < b.len() && b[i].is_ascii_whitespace() {
                    i += 1;
                }
                let s = i;
                while i < b.len() && !b[i].is_ascii_whitespace() {
                    i += 1;
                }
                self.pos = i;
                if s == i {
                    return Err(self.err(b.len(), "the file ends inside the data".into()));
                }
                let tok = &b[s..i];
                let v = if ty.is_float() {
                    parse_f32(tok).map(f64::from)
                } else {
                    crate::number::parse_i64(tok).map(|v| v as f64)
                };
                v.ok_or_else(|| {
                    let t = crate::error::show_token(tok);
                    self.err(s, format!("expected a number, found `{t}`"))
                })
            }
        }
    }
}

/// Parses a PLY mesh held in memory.
pub fn parse_ply(name: &str, bytes: &[u8]) -> Result<MeshData, FormatError> {
    let syntax = |line: usize, msg: String| FormatError::syntax(name, line, msg);
    if !bytes.starts_with(b"ply") {
        return Err(FormatError::new(
            name,
            Location::Offset(0),
            ErrorKind::BadMagic {
                format: "PLY (first line `ply`)",
            },
        ));
    }
    let mut pos = 0;
    let mut line = 0;
    let mut enc = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        if pos >= bytes.len() {
            return Err(syntax(line, "the header has no `end_header`".into()));
        }
        let end = memchr::memchr(b'\n', &bytes[pos..]).map_or(bytes.len(), |e| pos + e);
        let raw = &bytes[pos..end];
        pos = (end + 1).min(bytes.len());
        line += 1;
        let t: Vec<&[u8]> = raw
            .split(|c| c.is_ascii_whitespace())
            .filter(|w| !w.is_empty())
            .collect();
        match t.first().copied() {
            None | Some(b"ply" | b"comment" | b"obj_info") => {}
            Some(b"format") => {
                enc = Some(match t.get(1).copied() {
                    Some(b"ascii") => Encoding::Ascii,
                    Some(b"binary_little_endian") => Encoding::Binary(Endian::Little),
                    Some(b"binary_big_endian") => Encoding::Binary(Endian::Big),
                    _ => {
                        return Err(syntax(
                            line,
                            "format: expected ascii, binary_little_endian or binary_big_endian"
                                .into(),
                        ))
                    }
                });
            }
            Some(b"element") => {
                let count = t
                    .get(2)
                    .and_then(|c| crate::number::parse_i64(c))
                    .and_then(|c| usize::try_from(c).ok())
                    .ok_or_else(|| syntax(line, "element: expected `element NAME COUNT`".into()))?;
                elements.push(Element {
                    name: t.get(1).unwrap_or(&&b""[..]).to_vec(),
                    count,
                    props: Vec::new(),
                    line,
                });
            }
            Some(b"property") => {
                let Some(el) = elements.last_mut() else {
                    return Err(syntax(line, "a property before any element".into()));
                };
                let bad = |what: &[u8]| {
                    let w = crate::error::show_token(what);
                    syntax(line, format!("property: unknown type `{w}`"))
                };
                let p = if t.get(1).copied() == Some(b"list") {
                    if t.len() < 5 {
                        return Err(syntax(
                            line,
                            "property list: expected `property list COUNT_TYPE ITEM_TYPE NAME`"
                                .into(),
                        ));
                    }
                    let c = Ty::parse(t[2]).ok_or_else(|| bad(t[2]))?;
                    if c.is_float() {
                        return Err(syntax(
                            line,
                            "property list: the count type must be an integer".into(),
                        ));
                    }
                    Property {
                        name: t[4].to_vec(),
                        list: Some(c),
                        ty: Ty::parse(t[3]).ok_or_else(|| bad(t[3]))?,
                    }
                } else {
                    if t.len() < 3 {
                        return Err(syntax(
                            line,
                            "property: expected `property TYPE NAME`".into(),
                        ));
                    }
                    Property {
                        name: t[2].to_vec(),
                        list: None,
                        ty: Ty::parse(t[1]).ok_or_else(|| bad(t[1]))?,
                    }
                };
                el.props.push(p);
            }
            Some(b"end_header") => break,
            Some(other) => {
                let o = crate::error::show_token(other);
                return Err(syntax(line, format!("unknown header keyword `{o}`")));
            }
        }
    }
    let Some(enc) = enc else {
        return Err(syntax(line, "the header has no `format` line".into()));
    };
    let mut body = Body {
        b: bytes,
        pos,
        name,
        enc,
    };
    let mut b = Builder::default();
    let mut corners = Vec::new();
    for el in &elements {
        // The smallest a row can be: fixed properties, and list counts with no items.
        let min_row: u64 = match enc {
            Encoding::Binary(_) => el
                .props
                .iter()
                .map(|p| p.list.unwrap_or(p.ty).size() as u64)
                .sum(),
            Encoding::Ascii => 2 * el.props.len() as u64,
        };
        let need = (el.count as u64).saturating_mul(min_row);
        let left = (bytes.len() - body.pos) as u64;
        if need > left + 1 {
            let ename = String::from_utf8_lossy(&el.name);
            let msg = format!(
                "element {ename} has {} rows of at least {min_row} bytes, but only {left} bytes follow the header",
                el.count
            );
            return Err(FormatError::new(
                name,
                Location::Line(el.line),
                ErrorKind::TooLarge(msg),
            ));
        }
        match el.name.as_slice() {
            b"vertex" => {
                let find = |n: &[u8]| {
                    el.props
                        .iter()
                        .position(|p| p.name == n && p.list.is_none())
                };
                let (Some(x), Some(y), Some(z)) = (find(b"x"), find(b"y"), find(b"z")) else {
                    return Err(syntax(
                        el.line,
                        "the vertex element needs properties x, y and z".into(),
                    ));
                };
                let rgb = match (find(b"red"), find(b"green"), find(b"blue")) {
                    (Some(r), Some(g), Some(bl)) => Some([r, g, bl]),
                    _ => None,
                };
                b.mesh.positions.reserve(el.count);
                let mut row = vec![0f64; el.props.len()];
                for _ in 0..el.count {
                    for (k, p) in el.props.iter().enumerate() {
                        row[k] = match p.list {
                            None => body.value(p.ty)?,
                            Some(c) => {
                                let n = body.value(c)? as usize;
                                for _ in 0..n {
                                    body.value(p.ty)?;
                                }
                                0.0
                            }
                        };
                    }
                    b.mesh.positions.push(gtubes_math::Vec3::new(
                        row[x] as f32,
                        row[y] as f32,
                        row[z] as f32,
                    ));
                    if let Some(c) = rgb {
                        b.mesh.colors.push(c.map(|k| {
                            if el.props[k].ty.is_float() {
                                unit_to_u8(row[k])
                            } else {
                                row[k].clamp(0.0, 255.0) as u8
                            }
                        }));
                    }
                }
            }
            b"face" => {
                let Some(vi) = el.props.iter().position(|p| {
                    p.list.is_some() && (p.name == b"vertex_indices" || p.name == b"vertex_index")
                }) else {
                    return Err(syntax(
                        el.line,
                        "the face element needs a list property vertex_indices".into(),
                    ));
                };
                for f in 0..el.count {
                    for (k, p) in el.props.iter().enumerate() {
                        match p.list {
                            None => {
                                body.value(p.ty)?;
                            }
                            Some(c) => {
                                let at = body.pos;
                                let n = body.value(c)?;
                                if n < 0.0 {
                                    return Err(
                                        body.err(at, format!("face {f}: negative corner count"))
                                    );
                                }
                                let n = n as usize;
                                if k == vi {
                                    corners.clear();
                                    for _ in 0..n {
                                        let at = body.pos;
                                        let i = body.value(p.ty)?;
                                        if !(0.0..=u32::MAX as f64).contains(&i) {
                                            return Err(body.err(
                                                at,
                                                format!(
                                                    "face {f}: vertex index {i} is out of range"
                                                ),
                                            ));
                                        }
                                        corners.push(i as u32);
                                    }
                                    b.polygon(&corners);
                                } else {
                                    for _ in 0..n {
                                        body.value(p.ty)?;
                                    }
                                }
                            }
                        }
                    }
                }
            }
            _ => {
                for _ in 0..el.count {
                    for p in &el.props {
                        let n = match p.list {
                            None => 1,
                            Some(c) => body.value(c)?.max(0.0) as usize,
                        };
                        for _ in 0..n {
                            body.value(p.ty)?;
                        }
                    }
                }
                let ename = String::from_utf8_lossy(&el.name);
                b.mesh
                    .warnings
                    .push(format!("{name}: element `{ename}` is ignored"));
            }
        }
    }
    b.finish(name)
}
