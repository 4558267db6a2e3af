//! Serde for fixed-size arrays longer than 32 (e.g. the 6×6 covariances), encoded as CDR fixed
//! arrays: the elements in order, no length prefix.

use serde::de::{Deserializer, Error, SeqAccess, Visitor};
use serde::ser::{SerializeTuple, Serializer};

/// Serialises `[T; N]` as a tuple of N elements.
pub fn serialize<S, T, const N: usize>(value: &[T; N], serializer: S) -> Result<S::Ok, S::Error>
where
    S: Serializer,
    T: serde::Serialize,
{
    let mut tuple = serializer.serialize_tuple(N)?;
    for element in value {
        tuple.serialize_element(element)?;
    }
    tuple.end()
}

/// Deserialises `[T; N]` from a tuple of N elements.
pub fn deserialize<'de, D, T, const N: usize>(deserializer: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: serde::Deserialize<'de> + Default + Copy,
{
    struct ArrayVisitor<T, const N: usize>(std::marker::PhantomData<T>);
    impl<'de, T, const N: usize> Visitor<'de> for ArrayVisitor<T, N>
    where
        T: serde::Deserialize<'de> + Default + Copy,
    {
        type Value = [T; N];
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "an array of {N} elements")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
            let mut out = [T::default(); N];
            for (i, slot) in out.iter_mut().enumerate() {
                *slot = seq
                    .next_element()?
                    .ok_or_else(|| A::Error::invalid_length(i, &self))?;
            }
            Ok(out)
        }
    }
    deserializer.deserialize_tuple(N, ArrayVisitor::<T, N>(std::marker::PhantomData))
}
