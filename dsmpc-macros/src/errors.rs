//! Collects every error of one declaration, so users see them all at once.

use std::fmt::Display;

/// Accumulated errors (the shape of serde_derive's `Ctxt`, without the drop guard:
/// every caller ends in [`Errors::finish`]).
#[derive(Default)]
pub struct Errors {
    errors: Vec<syn::Error>,
}

impl Errors {
    pub fn new() -> Self {
        Self::default()
    }

    /// Records an error on the tokens of `at`.
    pub fn at<T: quote::ToTokens, M: Display>(&mut self, at: T, message: M) {
        self.errors.push(syn::Error::new_spanned(at, message));
    }

    pub fn push(&mut self, error: syn::Error) {
        self.errors.push(error);
    }

    pub fn is_empty(&self) -> bool {
        self.errors.is_empty()
    }

    /// `Ok(value)` if no error was recorded, else all errors combined.
    pub fn finish<T>(self, value: T) -> syn::Result<T> {
        let mut iter = self.errors.into_iter();
        match iter.next() {
            None => Ok(value),
            Some(mut first) => {
                for e in iter {
                    first.combine(e);
                }
                Err(first)
            }
        }
    }
}
