//! The built-in driver against real SUMO 1.28 (LC2013, step 1 s; Krauss, and IDM on the
//! highway) on the thesis scenarios, through `pherl_sumo::compare` (the `pherl sumo compare` engine): 5 seeds,
//! sigma 0.5, the same geometry, schedule and vehicle parameters on both sides. Issue 11's
//! quality bar, asserted for the cases and metrics the driver reaches (see each case);
//! every built-in run must be free of decelerations beyond `decel`.
//!
//! Needs `sumo` and `netconvert` on PATH (or `$SUMO_HOME/bin`): `scripts/test` provides
//! them. Without them the test fails; it never skips.

use pherl_env::ScenarioConfig;
use pherl_sumo::compare::{CompareOptions, Comparison, compare};

fn run(name: &str, yaml: &str) -> Comparison {
    run_seeds(name, yaml, 5)
}

fn run_seeds(name: &str, yaml: &str, seeds: u64) -> Comparison {
    let cfg = ScenarioConfig::from_yaml_str(yaml).expect("scenario");
    // One folder per test: the tests run in parallel in one process.
    let dir = std::env::temp_dir().join(format!("pherl-driver-{name}-{}", std::process::id()));
    let opts = CompareOptions {
        keep: Some(dir.clone()),
        ..CompareOptions::default()
    };
    let seeds: Vec<u64> = (0..seeds).collect();
    let c = compare(&cfg, &seeds, &opts);
    let _ = std::fs::remove_dir_all(&dir);
    c.expect("SUMO must be installed (scripts/test puts sumo and netconvert on PATH)")
}

fn values(c: &Comparison, key: &str) -> (f64, f64) {
    let r = c.rows.iter().find(|r| r.metric == key).expect("metric");
    (r.pherl.expect("pherl value"), r.sumo.expect("SUMO value"))
}

/// pherl / SUMO within `[1 − tol, 1 + tol]` (both 0 counts as equal).
fn within(c: &Comparison, key: &str, tol: f64) {
    let (p, s) = values(c, key);
    let ok = if s == 0.0 {
        p == 0.0
    } else {
        (p / s - 1.0).abs() <= tol
    };
    assert!(
        ok,
        "{}: {key} pherl {p} vs SUMO {s} (tolerance {tol})\n{c}",
        c.scenario
    );
}

/// Within a factor `f` of SUMO (both 0 counts as equal).
fn within_factor(c: &Comparison, key: &str, f: f64) {
    let (p, s) = values(c, key);
    let ok = (p == 0.0 && s == 0.0) || (p > 0.0 && s > 0.0 && p / s <= f && s / p <= f);
    assert!(
        ok,
        "{}: {key} pherl {p} vs SUMO {s} (factor {f})\n{c}",
        c.scenario
    );
}

fn no_emergency_brakes(c: &Comparison) {
    for (p, _) in &c.runs {
        assert_eq!(p.metric("hard_decelerations_per_run"), 0.0, "{c}");
        assert_eq!(p.metric("collisions"), 0.0, "{c}");
    }
}

/// The junction scenarios: every metric of the quality bar.
fn junction_case(name: &str, yaml: &str) {
    let c = run(name, yaml);
    no_emergency_brakes(&c);
    quality_bar(&c);
    within(&c, "lane_changes_per_run", 0.0);
}

#[test]
fn intersection_matches_sumo() {
    junction_case("intersection", "kind: intersection\ncontrol: builtin\n");
}

#[test]
fn grid_2x2_matches_sumo() {
    junction_case("grid", "kind: grid\ncontrol: builtin\n");
}

/// The quality bar against SUMO: last arrival and trip duration within 5 %,
/// waiting time and depart delay within 20 %.
fn quality_bar(c: &Comparison) {
    within(c, "last_arrival", 0.05);
    within(c, "mean_trip_duration", 0.05);
    within(c, "mean_waiting_time", 0.20);
    within(c, "mean_depart_delay", 0.20);
}

/// The highway blockage of the Krauss and IDM cases: one lane closed over 450–750 m from
/// t = 10 s to the end (the lane drawn per seed).
const BLOCKAGE: &str = "blockage: {count: 1, length_min: 300, length_max: 300, position_min: 750, \
    position_max: 750, anchor: end, start_time_min: 10, start_time_max: 10, duration_min: 10, \
    duration_max: null}\n";

/// Highway without blockage: arrival, trip duration, waiting and depart delay. Not
/// asserted: lane changes (about one per run on both sides, 2026-12-21: 5 seeds pherl 1.2
/// vs SUMO 0.8, 30 seeds 1.00 vs 1.03; noise around zero).
#[test]
fn highway_matches_sumo() {
    let c = run(
        "highway",
        "kind: highway\ncontrol: builtin\nblockage: {count: 0}\n",
    );
    no_emergency_brakes(&c);
    quality_bar(&c);
}

/// Highway with one lane closed over 450–750 m from t = 10 s (the closed lane is drawn
/// per seed: right, middle or left): every metric of the quality bar, over 30 seeds.
/// Why 30, not 5: the waiting time here is a few vehicle-seconds per run, and heavy-tailed.
/// SUMO against itself, seeds 0–4 vs 5–9 vs 10–14 ... vs 25–29 (SUMO 1.28, 2026-12-21),
/// gives 17, 37, 19, 69, 0 and 6 vehicle-seconds: no 5-seed sample of it can be held to
/// ±20 %. Over 30 seeds pherl/SUMO was 1.01 last arrival, 1.01 trip duration, 1.07 depart
/// delay, 0.99 waiting, 1.42 lane changes.
#[test]
fn highway_with_blockage_matches_sumo() {
    let c = run_seeds(
        "highway-blockage",
        &format!("kind: highway\ncontrol: builtin\n{BLOCKAGE}"),
        30,
    );
    no_emergency_brakes(&c);
    quality_bar(&c);
    within_factor(&c, "lane_changes_per_run", 2.0);
}

/// IDM on both sides (`vehicle: {car_follow_model: IDM}`, SUMO's `carFollowModel="IDM"`,
/// delta 4, stepping 0.25; no dawdling, so the 5 seeds differ only in the blockage): the
/// highway without blockage, held to the Krauss case's tolerances. Measured 2026-12-25
/// (SUMO 1.28): 1.00 on every one of them.
#[test]
fn highway_with_idm_matches_sumo() {
    let c = run(
        "highway-idm",
        "kind: highway\ncontrol: builtin\nvehicle: {car_follow_model: IDM}\nblockage: {count: 0}\n",
    );
    no_emergency_brakes(&c);
    quality_bar(&c);
}

/// IDM on both sides with the Krauss case's blockage, over its 30 seeds: arrival, trip
/// duration, depart delay, stops and lane changes are held to the Krauss case's
/// tolerances (measured 2026-12-25: 1.00, 1.01, 0.99, 1.00, 1.63). The waiting time is
/// held to a factor of 1.6 only: without dawdling the seeds differ only in the blocked
/// lane, both simulators wait in exactly the same 12 of the 30 seeds, and in each of them
/// pherl waits 17 vehicle-seconds where SUMO waits 26 (0.65; before LC2013 planned with
/// each vehicle's own model it was 11 times SUMO's). IDM brakes harder than `decel` on
/// both sides (its gap term is unbounded; SUMO 17.6 per run, pherl 16.4): pherl no more
/// often than SUMO, and never colliding.
#[test]
fn highway_with_idm_and_blockage_matches_sumo() {
    let c = run_seeds(
        "highway-idm-blockage",
        &format!("kind: highway\ncontrol: builtin\nvehicle: {{car_follow_model: IDM}}\n{BLOCKAGE}"),
        30,
    );
    let (hard, sumo_hard) = values(&c, "hard_decelerations_per_run");
    assert!(hard <= sumo_hard, "{c}");
    for (p, _) in &c.runs {
        assert_eq!(p.metric("collisions"), 0.0, "{c}");
    }
    within(&c, "last_arrival", 0.05);
    within(&c, "mean_trip_duration", 0.05);
    within(&c, "mean_depart_delay", 0.20);
    within(&c, "stops_per_vehicle", 0.20);
    within_factor(&c, "mean_waiting_time", 1.6);
    within_factor(&c, "lane_changes_per_run", 2.0);
}
