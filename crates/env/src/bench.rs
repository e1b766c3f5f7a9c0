//! Benchmarks of agent-steps per second (placeholder, filled below).
