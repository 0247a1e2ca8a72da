//! highway-env kinematics rewards (filled in by the oracle work).
