//! Attitude from vector observations: QUEST, the q-method, and the attitude covariance.
