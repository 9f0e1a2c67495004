//! A back end that prints what would be sent.
