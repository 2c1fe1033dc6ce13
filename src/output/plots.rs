//! Placeholder: energy bar charts land here.
