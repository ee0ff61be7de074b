//! Players: map observations to actions.
//!
//! Empty for now. It will hold HITTER's model-based planner (ball estimation, flight and bounce
//! prediction to a hitting plane, racket velocity from restitution), the scripted striker that
//! executes it, and neural policies that learn residuals on top of it. The arena's reference
//! controllers (`arena::scripted`: idle, tracker) are the only players today.
