//! A simulator's state as plain 64-bit words, to save it (Python's pickle)
//! and read it back into a simulator of the same scenario.
//!
//! Each part of a simulator that stepping changes lists its fields once with
//! [`persist!`]; floats are kept as their bits, so a state read back steps on
//! to exactly the same numbers. The configuration (the scenario) is not in
//! the words: they are read into a simulator built from the same scenario,
//! and every length (a carved surface's grid) must match it.

use crate::error::{Error, Result};
use nalgebra::SVector;

/// The words of a state, read front to back.
pub struct Words<'a>(&'a [u64]);

impl<'a> Words<'a> {
    /// Reads from `w`.
    pub fn new(w: &'a [u64]) -> Self {
        Words(w)
    }

    /// The next word, or an error at the end.
    pub fn word(&mut self) -> Result<u64> {
        let (&v, rest) = self.0.split_first().ok_or_else(mismatch)?;
        self.0 = rest;
        Ok(v)
    }

    /// Whether every word has been read.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// The error of a state that does not fit the simulator it is read into.
pub fn mismatch() -> Error {
    Error::invalid(
        "state",
        "a state that does not fit this simulator",
        "a state saved from a simulator of this scenario and controller",
    )
}

/// A part of a simulator's state that can be written as words and read back.
pub trait Persist {
    /// Appends this part's words to `out`.
    fn save(&self, out: &mut Vec<u64>);
    /// Reads this part back from `w` (the words `save` wrote).
    fn load(&mut self, w: &mut Words<'_>) -> Result<()>;
}

impl Persist for f64 {
    fn save(&self, out: &mut Vec<u64>) {
        out.push(self.to_bits());
    }
    fn load(&mut self, w: &mut Words<'_>) -> Result<()> {
        *self = f64::from_bits(w.word()?);
        Ok(())
    }
}

impl Persist for u64 {
    fn save(&self, out: &mut Vec<u64>) {
        out.push(*self);
    }
    fn load(&mut self, w: &mut Words<'_>) -> Result<()> {
        *self = w.word()?;
        Ok(())
    }
}

impl Persist for u32 {
    fn save(&self, out: &mut Vec<u64>) {
        out.push(u64::from(*self));
    }
    fn load(&mut self, w: &mut Words<'_>) -> Result<()> {
        *self = u32::try_from(w.word()?).map_err(|_| mismatch())?;
        Ok(())
    }
}

impl Persist for bool {
    fn save(&self, out: &mut Vec<u64>) {
        out.push(u64::from(*self));
    }
    fn load(&mut self, w: &mut Words<'_>) -> Result<()> {
        *self = match w.word()? {
            0 => false,
            1 => true,
            _ => return Err(mismatch()),
        };
        Ok(())
    }
}

impl<T: Persist, const N: usize> Persist for [T; N] {
    fn save(&self, out: &mut Vec<u64>) {
        self.iter().for_each(|v| v.save(out));
    }
    fn load(&mut self, w: &mut Words<'_>) -> Result<()> {
        self.iter_mut().try_for_each(|v| v.load(w))
    }
}

impl<const N: usize> Persist for SVector<f64, N> {
    fn save(&self, out: &mut Vec<u64>) {
        self.iter().for_each(|v| v.save(out));
    }
    fn load(&mut self, w: &mut Words<'_>) -> Result<()> {
        self.iter_mut().try_for_each(|v| v.load(w))
    }
}

impl<A: Persist, B: Persist> Persist for (A, B) {
    fn save(&self, out: &mut Vec<u64>) {
        self.0.save(out);
        self.1.save(out);
    }
    fn load(&mut self, w: &mut Words<'_>) -> Result<()> {
        self.0.load(w)?;
        self.1.load(w)
    }
}

/// A vector of the length the scenario gives it (a tabulated surface): its
/// length is written and must match on reading.
impl Persist for Vec<f64> {
    fn save(&self, out: &mut Vec<u64>) {
        out.push(self.len() as u64);
        self.iter().for_each(|v| v.save(out));
    }
    fn load(&mut self, w: &mut Words<'_>) -> Result<()> {
        if w.word()? != self.len() as u64 {
            return Err(mismatch());
        }
        self.iter_mut().try_for_each(|v| v.load(w))
    }
}

/// Implements [`Persist`] for a struct by its listed fields, in order.
macro_rules! persist {
    ($ty:ty { $($field:ident),* $(,)? }) => {
        impl $crate::snapshot::Persist for $ty {
            fn save(&self, out: &mut Vec<u64>) {
                $( $crate::snapshot::Persist::save(&self.$field, out); )*
            }
            fn load(&mut self, w: &mut $crate::snapshot::Words<'_>) -> $crate::error::Result<()> {
                $( $crate::snapshot::Persist::load(&mut self.$field, w)?; )*
                Ok(())
            }
        }
    };
}
pub(crate) use persist;
