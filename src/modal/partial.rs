//! Placeholder: the shift-invert partial eigensolver lands here.
