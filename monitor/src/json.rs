//! JSON written straight into a byte buffer, for the messages a recording
//! writes every step.
//!
//! serde_json spends most of a recorded step in its generic machinery: a
//! call and an escape scan for every key, a float formatter for every
//! number, many small copies. Here a message type lists its fields once
//! ([`json_object!`]); its keys are written as literal fragments, and a
//! number that is a whole number of hundredths (the scene's coordinates,
//! sizes and colours) is written from an integer. Every type writes
//! exactly the bytes serde_json writes for its derived `Serialize` form (the
//! tests compare the two on generated values), so a reader cannot tell
//! which wrote a message.

/// A value that writes itself as JSON.
pub(crate) trait ToJson {
    fn to_json(&self, o: &mut Vec<u8>);
}

/// Write `v` as JSON into `o`, which is cleared first.
pub(crate) fn encode<T: ToJson + ?Sized>(o: &mut Vec<u8>, v: &T) {
    o.clear();
    v.to_json(o);
}

impl ToJson for f32 {
    /// serde_json's form: the shortest decimal that reads back as the same
    /// `f32` (zmij), `null` if not finite. A whole number of hundredths
    /// below 10,000 in magnitude is written from the integer: its shortest
    /// form is that decimal, since the next hundredth is many units in the
    /// last place away.
    #[inline]
    fn to_json(&self, o: &mut Vec<u8>) {
        let v = *self;
        let k = (v * 100.0).round();
        if k.abs() < 1e6 && k / 100.0 == v && !(v == 0.0 && v.is_sign_negative()) {
            hundredths(o, k as i32);
        } else if v.is_finite() {
            o.extend_from_slice(zmij::Buffer::new().format_finite(v).as_bytes());
        } else {
            o.extend_from_slice(b"null");
        }
    }
}

/// `k / 100` as the shortest decimal with at least one fractional digit:
/// 3300 is `33.0`, 3330 `33.3`, 3331 `33.31`, -5 `-0.05`.
fn hundredths(o: &mut Vec<u8>, k: i32) {
    if k < 0 {
        o.push(b'-');
    }
    let k = k.unsigned_abs();
    o.extend_from_slice(itoa::Buffer::new().format(k / 100).as_bytes());
    let frac = k % 100;
    o.push(b'.');
    o.push(b'0' + (frac / 10) as u8);
    if !frac.is_multiple_of(10) {
        o.push(b'0' + (frac % 10) as u8);
    }
}

impl ToJson for f64 {
    #[inline]
    fn to_json(&self, o: &mut Vec<u8>) {
        match self.is_finite() {
            true => o.extend_from_slice(zmij::Buffer::new().format_finite(*self).as_bytes()),
            false => o.extend_from_slice(b"null"),
        }
    }
}

macro_rules! integers {
    ($($t:ty),*) => {$(
        impl ToJson for $t {
            #[inline]
            fn to_json(&self, o: &mut Vec<u8>) {
                o.extend_from_slice(itoa::Buffer::new().format(*self).as_bytes());
            }
        }
    )*};
}
integers!(u8, u32, i32, u64, usize);

impl ToJson for bool {
    #[inline]
    fn to_json(&self, o: &mut Vec<u8>) {
        o.extend_from_slice(if *self { b"true" } else { b"false" });
    }
}

impl ToJson for str {
    /// Quoted; a string that needs escapes (none of the recorder's names
    /// do) goes through serde_json.
    fn to_json(&self, o: &mut Vec<u8>) {
        if self.bytes().all(|b| b >= 0x20 && b != b'"' && b != b'\\') {
            o.push(b'"');
            o.extend_from_slice(self.as_bytes());
            o.push(b'"');
        } else {
            // Writing into a Vec cannot fail, and a str always serializes.
            let _ = serde_json::to_writer(&mut *o, self);
        }
    }
}

impl ToJson for String {
    #[inline]
    fn to_json(&self, o: &mut Vec<u8>) {
        self.as_str().to_json(o)
    }
}

impl<T: ToJson + ?Sized> ToJson for &T {
    #[inline]
    fn to_json(&self, o: &mut Vec<u8>) {
        (**self).to_json(o)
    }
}

impl<T: ToJson> ToJson for Option<T> {
    #[inline]
    fn to_json(&self, o: &mut Vec<u8>) {
        match self {
            Some(v) => v.to_json(o),
            None => o.extend_from_slice(b"null"),
        }
    }
}

impl<T: ToJson> ToJson for [T] {
    fn to_json(&self, o: &mut Vec<u8>) {
        o.push(b'[');
        for (k, v) in self.iter().enumerate() {
            if k > 0 {
                o.push(b',');
            }
            v.to_json(o);
        }
        o.push(b']');
    }
}

impl<T: ToJson> ToJson for Vec<T> {
    #[inline]
    fn to_json(&self, o: &mut Vec<u8>) {
        self.as_slice().to_json(o)
    }
}

impl<T: ToJson, const N: usize> ToJson for [T; N] {
    #[inline]
    fn to_json(&self, o: &mut Vec<u8>) {
        self.as_slice().to_json(o)
    }
}

/// `ToJson` for a struct as serde derives it: an object with the fields in
/// the order given, which must be the declaration order; a field may be
/// written under another key (`kind as "type"`), and optional fields after
/// `skip_none` are left out when `None` (serde's `skip_serializing_if =
/// "Option::is_none"`).
macro_rules! json_object {
    ($t:ident $(<$lt:lifetime>)? { $($f:ident $(as $key:literal)?),+ $(,)? } $(skip_none { $($opt:ident),+ })?) => {
        impl $(<$lt>)? $crate::json::ToJson for $t $(<$lt>)? {
            fn to_json(&self, o: &mut Vec<u8>) {
                let mut sep = b'{';
                $(
                    o.push(sep);
                    sep = b',';
                    o.extend_from_slice(json_object!(@key $f $($key)?).as_bytes());
                    $crate::json::ToJson::to_json(&self.$f, o);
                )+
                let _ = sep;
                $($(
                    if let Some(v) = &self.$opt {
                        o.push(b',');
                        o.extend_from_slice(json_object!(@key $opt).as_bytes());
                        $crate::json::ToJson::to_json(v, o);
                    }
                )+)?
                o.push(b'}');
            }
        }
    };
    (@key $f:ident) => { concat!("\"", stringify!($f), "\":") };
    (@key $f:ident $key:literal) => { concat!("\"", $key, "\":") };
}
pub(crate) use json_object;

/// Test helper: `v` written here is what serde_json writes, byte for byte.
#[cfg(test)]
pub(crate) fn same<T: ToJson + serde::Serialize + ?Sized>(v: &T) {
    let mut o = Vec::new();
    encode(&mut o, v);
    assert_eq!(String::from_utf8(o).unwrap(), serde_json::to_string(v).unwrap());
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn numbers_are_written_as_serde_json_writes_them() {
        for v in [
            0.0f32,
            -0.0,
            1.0,
            -1.0,
            0.5,
            0.05,
            -0.05,
            0.55,
            0.01,
            33.31,
            9999.99,
            -9999.99,
            10_000.0,
            1e-5,
            1e-7,
            123_456.78,
            3.4e38,
            f32::MIN_POSITIVE,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ] {
            same(&v);
        }
        for v in [0.0f64, 1.5, -2.25e-9, f64::NAN] {
            same(&v);
        }
        same(&[u32::MAX, 0]);
        same(&[i32::MIN, -1]);
        same(&u64::MAX);
        same(&usize::MAX);
        same(&255u8);
        same(&true);
        same(&false);
    }

    #[test]
    fn strings_are_quoted_and_escaped_as_serde_json_does() {
        for s in ["", "arena", "trail-17", "a\"b", "back\\slash", "line\nfeed", "\u{1}", "é"] {
            same(s);
        }
        same(&Some("x"));
        same(&None::<u32>);
        same(&[[1.0f32, 2.5]; 2]);
        same(&([] as [u8; 0]));
    }

    #[derive(serde::Serialize)]
    struct Renamed<'a> {
        #[serde(rename = "type")]
        kind: u8,
        name: &'a str,
        xs: &'a [f32],
    }
    json_object!(Renamed<'a> { kind as "type", name, xs });

    #[derive(serde::Serialize)]
    struct Optional {
        step: u32,
        #[serde(skip_serializing_if = "Option::is_none")]
        a: Option<u32>,
        #[serde(skip_serializing_if = "Option::is_none")]
        b: Option<bool>,
    }
    json_object!(Optional { step } skip_none { a, b });

    #[test]
    fn an_object_has_its_fields_in_order_under_their_keys() {
        same(&Renamed { kind: 2, name: "robots", xs: &[0.25, 1.0 / 3.0] });
        same(&Renamed { kind: 0, name: "", xs: &[] });
        for (a, b) in [(None, None), (Some(7), None), (None, Some(true)), (Some(0), Some(false))] {
            same(&Optional { step: 3, a, b });
        }
    }

    proptest! {
        #[test]
        fn any_f32_is_written_as_serde_json_writes_it(bits in any::<u32>()) {
            same(&f32::from_bits(bits));
        }

        #[test]
        fn hundredths_are_written_as_serde_json_writes_them(k in -1_200_000i32..1_200_000) {
            same(&((k as f32) / 100.0));
            same(&(((k as f32) * 0.01 * 100.0).round() / 100.0));
        }

        #[test]
        fn coordinates_are_written_as_serde_json_writes_them(v in -100.0f32..100.0) {
            same(&v);
            same(&((v * 100.0).round() / 100.0));
        }
    }
}
