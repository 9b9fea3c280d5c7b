//! The radio against a hostile agent: what one agent sends that no robot
//! can have sent honestly is refused by every receiver, and the recording
//! names who sent it (issue 31's radio poison).

use crate::harness::{fleet_id, run_recorded};
use crate::recording::messages;

/// Robot 3's agent sends, every step instead of its own message, steps
/// near `u32::MAX` (a whole ring's worth every four steps), a step read
/// long ago, 40 senders that are no robot, and positions and goals that
/// are not numbers. The other robots' radio is what it is when robot 3
/// simply sends nothing: the same run (digest), the same messages heard
/// by the same robots, no gap; and the recording names robot 3.
#[test]
fn a_poisoning_agent_leaves_the_others_radio_as_a_silent_one_does_and_is_named() {
    let args = |mode: &str| {
        let mut a: Vec<String> =
            ["--robots", "4", "--work", "7", "--comm", "goal", "--seed", "3", "--misbehave"].map(String::from).to_vec();
        a.push(format!("3={mode}"));
        a
    };
    let run = |mode: &str| {
        let id = fleet_id(&format!("radio-{mode}"));
        let a = args(mode);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        run_recorded(&id, &a)
    };
    let (silent, silent_bytes) = run("mute-radio");
    let (poison, poison_bytes) = run("poison-radio");
    for key in ["steps", "digest", "completed", "world", "faults"] {
        assert_eq!(poison[key], silent[key], "{key}\nsilent: {silent}\npoison: {poison}");
    }
    let (silent, poison) = (messages(&silent_bytes), messages(&poison_bytes));
    let delivered = |m: &serde_json::Value| m["delivered"].as_array().map_or(0, Vec::len);
    let heard: usize = silent["/radio"].iter().map(delivered).sum();
    assert!(heard > 100, "the robots hear one another ({heard} deliveries)");
    assert_eq!(poison["/radio"], silent["/radio"], "the same messages, heard by the same robots");
    assert!(poison["/radio"].iter().all(|m| m["sender"] != 3), "nothing of robot 3's is recorded as sent");
    let notes: Vec<&str> = poison["/events"].iter().filter_map(|e| e["message"].as_str()).collect();
    for why in [
        "its step lies beyond the steps the delay allows",
        "its step was read already",
        "its position or goal is not a finite number",
    ] {
        assert!(
            notes.iter().any(|n| n.starts_with("robot 3 sent a radio message the radio refuses") && n.contains(why)),
            "no note names robot 3 for {why:?}: {notes:#?}"
        );
        assert!(
            notes.iter().any(|n| n.starts_with("robot 3 sent ") && n.ends_with(&format!("the radio refused: {why}"))),
            "no count of robot 3's messages for {why:?}: {notes:#?}"
        );
    }
    assert!(
        notes.iter().any(|n| n.contains("calling itself robot 4 (no robot of this fleet)")),
        "the senders that are no robot are named as such: {notes:#?}"
    );
    let silent_notes: Vec<&str> = silent["/events"].iter().filter_map(|e| e["message"].as_str()).collect();
    assert!(!silent_notes.iter().any(|n| n.contains("the radio refuse")), "a silent agent is refused nothing");
}
