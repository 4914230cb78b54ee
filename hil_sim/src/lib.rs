//! Host-in-the-loop simulator.
