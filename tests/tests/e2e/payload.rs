//! Where zero-copy pays: `fleet bench --only payload` measures payload
//! round trips over both transports beside their floors, and a fleet of
//! `depth64` robots carries its images to the agents intact without
//! changing the run.

use crate::harness::{assert_clean, assert_refused, exclusive, fleet, fleet_id, sim_json, start};
use std::time::Duration;

/// The payload part's JSON: every size polling then blocking, each over
/// both transports with its count, its ratio and each against its floor
/// (measured in the same invocation); the depth fleet's four runs, the
/// same run each (the bench checks that), with and without images.
#[test]
fn the_payload_bench_reports_every_size_beside_its_floor() {
    let _alone = exclusive();
    let args = [
        "bench",
        "--only",
        "payload",
        "--payload-sizes",
        "64,65536",
        "--floor-count",
        "200",
        "--payload-robots",
        "2",
        "--lockstep-steps",
        "120",
        "--json",
    ];
    let running = start(&args, Duration::from_secs(240));
    let pid = running.pid();
    let r = running.wait();
    let v = r.json();
    let modes: Vec<&str> = v["floor"].as_array().unwrap().iter().map(|f| f["mode"].as_str().unwrap()).collect();
    assert_eq!(modes, ["busy", "event", "socket-busy", "socket", "futex"]);
    let figures = v["payload"].as_array().unwrap();
    let rows: Vec<(&str, u64, &str)> = figures
        .iter()
        .map(|f| (f["reads"].as_str().unwrap(), f["bytes"].as_u64().unwrap(), f["wait"].as_str().unwrap()))
        .collect();
    let mut expected = Vec::new();
    for reads in ["all", "header"] {
        for bytes in [64, 65536] {
            expected.extend(["polling", "blocking"].map(|wait| (reads, bytes, wait)));
        }
    }
    assert_eq!(rows, expected);
    for f in figures {
        for side in ["iceoryx2", "socket"] {
            // A tenth of --floor-count, at least 100.
            assert_eq!(f[side]["count"], 100, "{side}: {f}");
            assert!(f[side]["p50_us"].as_f64().unwrap() > 0.0, "{side}: {f}");
        }
        for k in ["ratio", "ratio_p99", "iceoryx2_vs_floor", "socket_vs_floor"] {
            assert!(f[k].as_f64().unwrap() > 0.0, "{k}: {f}");
        }
        let ratio = f["socket"]["p50_us"].as_f64().unwrap() / f["iceoryx2"]["p50_us"].as_f64().unwrap();
        assert!((ratio - f["ratio"].as_f64().unwrap()).abs() < 1e-9, "{f}");
    }
    let fleets = v["depth_fleet"].as_array().unwrap();
    assert_eq!(fleets.len(), 1, "{v}");
    let d = &fleets[0];
    assert_eq!((d["robots"].as_u64(), d["image_bytes"].as_u64()), (Some(2), Some(16 + 4 * 64 * 64)));
    let digest = &d["iceoryx2"]["digest"];
    for run in ["iceoryx2", "iceoryx2_image", "sockets", "sockets_image"] {
        assert_eq!(&d[run]["digest"], digest, "{run}: {d}");
        assert!(d[run]["step"]["count"].as_u64().unwrap() > 0, "{run}: {d}");
    }
    // Each image frame is its own: the slices are as big as without.
    assert_eq!(d["sockets"]["slice_bytes"], d["sockets_image"]["slice_bytes"]);
    for k in ["image_cost_iceoryx2_us", "image_cost_sockets_us", "ratio"] {
        assert!(d[k].as_f64().is_some(), "{k}: {d}");
    }
    for prefix in ["pay", "floor"] {
        assert_clean(&format!("{prefix}{pid}"));
    }
}

#[test]
fn bad_payload_sizes_are_named() {
    assert_refused(
        "bench",
        &[
            (&["--only", "payload", "--payload-sizes", "64,100"], "'100'"),
            (&["--only", "payload", "--payload-sizes", "1G"], "'1G'"),
            (&["--only", "payload", "--payload-sizes", "0"], "'0'"),
        ],
    );
}

/// Every agent of a `depth64` fleet (real processes) reads an image per
/// step whose checksum matches, and the run is the in-process run and the
/// baseline's, step for step.
#[test]
fn a_depth_fleet_carries_its_images_intact_and_runs_the_same_run() {
    let id = fleet_id("depth");
    let common = ["--profile", "depth64", "--robots", "3", "--work", "3", "--max-steps", "150"];
    let mut args = vec!["run", "--json", "--fleet-id", &id];
    args.extend_from_slice(&common);
    let r = fleet(&args, Duration::from_secs(240));
    let v = r.json();
    assert_clean(&id);
    let steps = v["steps"].as_u64().unwrap();
    assert!(steps > 10, "{v}");
    for i in 0..3 {
        let line = format!("robot-agent {i}: {steps} depth images read, intact; 0 missing");
        assert!(r.stderr.contains(&line), "no {line:?} in {}", r.stderr);
    }
    let sim = sim_json(&common);
    let baseline = sim_json(&["--robots", "3", "--work", "3", "--max-steps", "150"]);
    for key in ["steps", "digest", "world"] {
        assert_eq!(v[key], sim[key], "{key}: across processes and in-process");
        assert_eq!(v[key], baseline[key], "{key}: with the camera and without");
    }
}

/// `fleet bench`'s files: what of process `pid`'s the temporary folder holds.
fn bench_files(pid: u32) -> Vec<String> {
    let ours = [format!("fleet.bench{pid}."), format!("fleet-floor-{pid}."), format!("fleet-bench-sweep-{pid}-")];
    std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|n| ours.iter().any(|o| n.starts_with(o.as_str())))
        .collect()
}

/// The processes whose parent is `pid`.
fn children(pid: u32) -> Vec<u32> {
    crate::harness::processes_whose("stat", "")
        .into_iter()
        .filter(|&c| {
            let stat = std::fs::read_to_string(format!("/proc/{c}/stat")).unwrap_or_default();
            stat.rsplit(')').next().and_then(|r| r.split_whitespace().nth(1)).and_then(|p| p.parse::<u32>().ok())
                == Some(pid)
        })
        .collect()
}

/// A long floor measurement: its peers and socket live for seconds.
const LONG_BENCH: [&str; 7] = ["bench", "--only", "payload", "--payload-sizes", "64", "--floor-count", "50000000"];

#[test]
fn a_bench_ends_within_2_s_of_sigterm_and_leaves_nothing() {
    let _alone = exclusive();
    let b = start(&LONG_BENCH, Duration::from_secs(60));
    let pid = b.pid();
    let mut peers = Vec::new();
    let started = crate::harness::eventually(Duration::from_secs(10), || {
        peers = children(pid);
        !peers.is_empty()
    });
    assert!(started, "the bench started no peer within 10 s");
    assert!(!bench_files(pid).is_empty(), "the bench keeps its files in its folder");
    crate::harness::signal(pid, "TERM");
    let t = std::time::Instant::now();
    let r = b.wait();
    assert!(t.elapsed() < Duration::from_secs(2), "SIGTERM ended the bench after {:?}", t.elapsed());
    assert_eq!(r.code, Some(130), "{}", r.stderr);
    // Their death signal is sent as the bench ends, and taken a moment later.
    let gone = crate::harness::eventually(Duration::from_secs(10), || peers.iter().all(|&p| !crate::harness::alive(p)));
    assert!(gone, "a peer outlived the bench: {peers:?}");
    assert_eq!(bench_files(pid), Vec::<String>::new());
}

/// The payload benchmark's peers of benchmark `pid` (`fleet floor-peer --id
/// payPID`), found by their command line: also one started after a look at
/// the benchmark's children.
fn payload_peers(pid: u32) -> Vec<u32> {
    crate::harness::processes_whose("cmdline", &format!("\0floor-peer\0--id\0pay{pid}\0"))
}

/// The moments (ms after the start) at which the test below kills a bench:
/// 10 drawn from ChaCha8 seeded with `seed`, over its start and its
/// measurement (the peers start after about half a second).
fn kill_moments(seed: u64) -> Vec<u64> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
    (0..10).map(|_| rng.random_range(0..2500)).collect()
}

#[test]
fn kill_moments_are_the_seeds() {
    assert_eq!(kill_moments(30), kill_moments(30));
    assert_ne!(kill_moments(30), kill_moments(31));
    assert!(kill_moments(30).iter().all(|&ms| ms < 2500));
}

/// SIGKILL at 10 random moments (seed FLEET_TEST_KILL_SEED, 30 unless set:
/// the seed and the moments are printed, so a failure replays): no process
/// lives on, and the next fleet command leaves none of its files.
#[test]
fn a_bench_killed_at_10_random_moments_leaves_no_process_and_no_file() {
    let _alone = exclusive();
    let seed = std::env::var("FLEET_TEST_KILL_SEED").map_or(30, |s| s.parse().expect("FLEET_TEST_KILL_SEED: a number"));
    let moments = kill_moments(seed);
    eprintln!("fleet bench killed at {moments:?} ms (FLEET_TEST_KILL_SEED={seed})");
    for delay_ms in moments {
        let at = format!("killed at {delay_ms} ms (FLEET_TEST_KILL_SEED={seed})");
        let b = start(&LONG_BENCH, Duration::from_secs(60));
        let pid = b.pid();
        std::thread::sleep(Duration::from_millis(delay_ms));
        let mut peers = children(pid);
        crate::harness::signal(pid, "KILL");
        let _ = b.wait();
        // Every peer it started, also one forked in the instant before the kill.
        peers.extend(payload_peers(pid));
        let gone = crate::harness::eventually(Duration::from_secs(10), || {
            peers.iter().all(|&p| !crate::harness::alive(p)) && payload_peers(pid).is_empty()
        });
        assert!(gone, "{at}: a peer lives on: {peers:?} {:?}", payload_peers(pid));
        // The next fleet command clears what it left.
        let id = fleet_id("after-bench");
        let r = fleet(
            &["run", "--fleet-id", &id, "--robots", "1", "--max-steps", "5", "--no-record"],
            Duration::from_secs(60),
        );
        assert_eq!(r.code, Some(0), "{at}: {}", r.stderr);
        assert_clean(&id);
        for own in [format!("bench{pid}"), format!("pay{pid}")] {
            let files = fleet_core::isolation::files(&own);
            assert!(files.is_empty(), "{at}: {own}'s files are left: {files:?}");
        }
        assert_eq!(bench_files(pid), Vec::<String>::new(), "{at}");
    }
}
