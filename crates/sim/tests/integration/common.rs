//! Helpers shared by the rfx-sim integration tests: the simulators at a given number of
//! physics sub-steps per control step.

use rfx_sim::{Arm, ArmConfig, ArmParams, CartPole, CartPoleConfig, Pendulum, PendulumConfig};

/// The default pendulum with `substeps` physics sub-steps per control step.
pub fn pendulum(substeps: usize) -> Pendulum {
    Pendulum::new(PendulumConfig {
        substeps,
        ..Default::default()
    })
    .unwrap()
}

/// The swing-up cart-pole with `substeps` physics sub-steps per control step.
pub fn cartpole(substeps: usize) -> CartPole {
    CartPole::new(CartPoleConfig {
        substeps,
        ..CartPoleConfig::swing_up()
    })
    .unwrap()
}

/// The arm with `params` and `substeps` physics sub-steps per control step.
pub fn arm(substeps: usize, params: ArmParams) -> Arm {
    Arm::new(ArmConfig {
        params,
        substeps,
        ..Default::default()
    })
    .unwrap()
}
