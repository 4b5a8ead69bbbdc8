//! The robot kinds, one file each, every one implementing [`super::robot::Robot`]: the planar
//! serial arm ([`planar`]), the paper's dual arm ([`dual`]), a serial arm in 3D from URDF
//! ([`spatial`]), and one given by its Denavit-Hartenberg table ([`dh`], on the spatial arm).

pub mod dh;
pub mod dual;
pub mod planar;
pub mod spatial;
