//! Time-domain dynamics of the full equation M q'' + C q' + [Kp + Ke(t)] q = F(t):
//! nominal kinematics, time-varying mesh stiffness, excitation, damping, integrators.

pub mod kinematics;
