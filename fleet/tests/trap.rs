//! The trap test of the busy noise gain (`fleet::trap`, docs/model.md "The
//! busy noise gain"): the scenes are traps, 0.1 does not leave them, and the
//! parameter set's gain is what the criterion gives.

use fleet::trap::{self, PASS, RADIUS, SCENES, SEEDS};
use fleet_core::params::Params;

#[test]
fn every_scene_holds_its_team_without_noise_and_none_without_the_pocket() {
    let quiet = trap::with_busy_gain(&Params::builtin(), 0.0);
    assert_eq!(trap::successes(RADIUS, &quiet).unwrap(), vec![0; SCENES.len()], "a scene is no trap");
    let noisy = trap::with_busy_gain(&Params::builtin(), 0.1);
    for scene in SCENES {
        assert_eq!(scene.successes(None, &noisy).unwrap(), SEEDS, "{scene:?} fails without the pocket");
    }
}

#[test]
fn at_gain_0_1_the_pocket_holds_robots() {
    let at = trap::with_busy_gain(&Params::builtin(), 0.1);
    let s = trap::successes(RADIUS, &at).unwrap();
    assert!(s.iter().any(|&n| n < PASS), "every scene is left at 0.1: {s:?}");
}

#[test]
fn the_busy_gain_is_the_one_the_trap_test_gives() {
    let params = Params::builtin();
    // Noise at the goal's gain or above would no longer be the paper's
    // "low gain": the search stops there.
    let found = trap::smallest_passing_gain(&params, params.schema.goal_gain.value).unwrap();
    let busy = params.schema.noise_gain_busy.value;
    assert_eq!(Some(busy), found, "schema.noise_gain_busy is not the smallest multiple of 0.05 that passes");
}
