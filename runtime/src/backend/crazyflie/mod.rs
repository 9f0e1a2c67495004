//! Crazyflies over the radio or UDP.
