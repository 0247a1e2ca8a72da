//! MuJoCo locomotion rewards (filled in by the oracle work).
