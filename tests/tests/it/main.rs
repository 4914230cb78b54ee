//! The whole-system tests, one test binary: the Fig. 1 demo, faults on the
//! timeline, goal adjustment and the live console in a real browser, on the
//! helpers in [`support`] and [`browser`].

mod browser;
mod console;
mod support;

mod demo;
mod faults;
mod goal_adjust;
mod netns;
mod ros1;
mod ros2;
mod ros_rig;
mod ros_sim;
