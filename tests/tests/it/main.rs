//! The whole-system tests, one test binary: the Fig. 1 demo, faults on the
//! timeline and goal adjustment, on the helpers in [`support`].

mod browser;
mod peers;
mod support;

mod demo;
mod faults;
mod goal_adjust;
