//! The fixed-rate flocking loop over any back end.
