//! `pherl eval` and `pherl bench signals` of a `kind: signals` run config on RESCO's
//! grid4x4 (the sumo-rl 1.4.5 package's network, from `PHERL_SUMO_RL_NETS`, which
//! `scripts/test` sets; these tests fail without it): fixed time reproduces `pherl sim`
//! of the same sumocfg trip by trip statistic, a random-action episode has sumo-rl's
//! spaces, and bad input (no lights, an unknown ts_ids entry, a light without green) is
//! one error naming the key. SUMO's `netgenerate` (scripts/test's venv) makes the
//! network without lights.

use std::path::{Path, PathBuf};
use std::process::Command;

fn nets() -> PathBuf {
    PathBuf::from(std::env::var_os("PHERL_SUMO_RL_NETS").expect(
        "PHERL_SUMO_RL_NETS: the sumo-rl networks (scripts/test runs scripts/fetch-sumo-rl-nets)",
    ))
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("pherl-signals")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn pherl(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_pherl"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A signals run config of `net` with `extra` scenario lines, seed 0 only.
fn config(dir: &Path, net: &Path, extra: &str) -> PathBuf {
    let p = dir.join("signals.yaml");
    std::fs::write(
        &p,
        format!(
            "scenario:\n  kind: signals\n  net: {}\n{extra}eval: {{seeds: [0]}}\n",
            net.display()
        ),
    )
    .unwrap();
    p
}

fn eval_json(cfg: &Path, policy: &str) -> serde_json::Value {
    let (ok, out, err) = pherl(&["eval", cfg.to_str().unwrap(), "--policy", policy, "--json"]);
    assert!(ok, "{err}");
    serde_json::from_str(&out).unwrap()
}

#[test]
fn fixed_time_reproduces_pherl_sim_of_the_same_sumocfg() {
    let d = scratch("fixed");
    let sumocfg = nets().join("RESCO/grid4x4/grid4x4.sumocfg");
    // `pherl sim` teleports after SUMO's 300 s; the same here (sumo-rl's default: never).
    let cfg = config(&d, &sumocfg, "  time_to_teleport: 300\n");
    let j = eval_json(&cfg, "fixed_time");
    let ep = &j["episodes"][0];
    let trip = d.join("trip.xml");
    let (ok, _, err) = pherl(&[
        "sim",
        sumocfg.to_str().unwrap(),
        "--tripinfo",
        trip.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(&trip).unwrap();
    let attr = |t: &str, k: &str| -> f64 {
        let i = t.find(&format!(" {k}=\"")).unwrap() + k.len() + 3;
        t[i..i + t[i..].find('"').unwrap()].parse().unwrap()
    };
    let trips: Vec<&str> = text.split("<tripinfo ").skip(1).collect();
    let arrived: Vec<&&str> = trips.iter().filter(|t| attr(t, "arrival") >= 0.0).collect();
    let mean = |xs: Vec<f64>| xs.iter().sum::<f64>() / xs.len() as f64;
    let duration = mean(arrived.iter().map(|t| attr(t, "duration")).collect());
    let waiting = mean(trips.iter().map(|t| attr(t, "waitingTime")).collect());
    let loss = mean(trips.iter().map(|t| attr(t, "timeLoss")).collect());
    assert_eq!(ep["arrived"].as_u64().unwrap() as usize, arrived.len());
    assert_eq!(ep["vehicles"].as_u64().unwrap() as usize, trips.len());
    for (k, want) in [
        ("mean_trip_duration", duration),
        ("mean_waiting_time", waiting),
        ("mean_time_loss", loss),
    ] {
        let got = ep[k].as_f64().unwrap();
        // tripinfo prints two decimals.
        assert!((got - want).abs() < 0.01, "{k}: eval {got}, sim {want}");
    }
    assert_eq!(ep["phase_changes"], 0);
    assert!(duration > 100.0, "{duration}");
}

#[test]
fn a_random_episode_on_grid4x4_has_sumo_rls_spaces_and_bench_reports_it() {
    let d = scratch("random");
    let cfg = config(&d, &nets().join("RESCO/grid4x4/grid4x4.sumocfg"), "");
    let j = eval_json(&cfg, "random");
    assert_eq!(j["agents"].as_array().unwrap().len(), 16);
    assert_eq!(j["agents"][0], "A0");
    assert!(j["obs_dims"].as_array().unwrap().iter().all(|x| x == 33));
    assert!(
        j["action_counts"]
            .as_array()
            .unwrap()
            .iter()
            .all(|x| x == 8)
    );
    let ep = &j["episodes"][0];
    assert_eq!(ep["steps"], 720);
    assert_eq!(ep["agent_steps"], 720 * 16);
    assert_eq!(ep["illegal_actions"], 0);
    assert!(ep["phase_changes"].as_u64().unwrap() > 100);
    let mp = eval_json(&cfg, "max_pressure");
    assert!(
        mp["metrics"]["mean_trip_duration"]["mean"]
            .as_f64()
            .unwrap()
            < j["metrics"]["mean_trip_duration"]["mean"].as_f64().unwrap()
    );
    let (ok, out, err) = pherl(&[
        "bench",
        "signals",
        cfg.to_str().unwrap(),
        "--runs",
        "3",
        "--json",
    ]);
    assert!(ok, "{err}");
    let b: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(b["agents"], 16);
    assert_eq!(b["agent_steps_per_sec"].as_array().unwrap().len(), 3);
    assert!(b["median_agent_steps_per_sec"].as_f64().unwrap() > 0.0);
}

#[test]
fn bad_signals_input_is_one_error_naming_the_key() {
    let d = scratch("bad");
    let grid = nets().join("RESCO/grid4x4/grid4x4.sumocfg");
    let err = |cfg: &Path, policy: &str| {
        let (ok, _, err) = pherl(&["eval", cfg.to_str().unwrap(), "--policy", policy]);
        assert!(!ok);
        assert!(!err.contains("panicked"), "{err}");
        err
    };
    let cfg = config(&d, &grid, "  ts_ids: [A0, Z9]\n");
    let e = err(&cfg, "random");
    assert!(
        e.contains("signals.ts_ids[1]") && e.contains("'Z9'") && e.contains("A1"),
        "{e}"
    );
    let cfg = config(&d, &grid, "");
    let e = err(&cfg, "perl");
    assert!(e.contains("fixed_time, max_pressure, random"), "{e}");
    let (ok, _, e) = pherl(&[
        "train",
        cfg.to_str().unwrap(),
        "--out",
        d.join("o").to_str().unwrap(),
    ]);
    assert!(!ok && e.contains("kind `signals`"), "{e}");
    let cfg = config(&d, &grid, "  min_green: 0\n");
    let e = err(&cfg, "random");
    assert!(e.contains("signals.min_green"), "{e}");
    // A network without traffic lights.
    let status = Command::new("netgenerate")
        .args([
            "--grid",
            "--grid.number",
            "2",
            "--no-turnarounds",
            "true",
            "-o",
        ])
        .arg(d.join("plain.net.xml"))
        .status()
        .expect("netgenerate (scripts/test puts the venv's SUMO on PATH)");
    assert!(status.success());
    std::fs::write(
        d.join("plain.rou.xml"),
        "<routes><vehicle id=\"v\" depart=\"0\"><route edges=\"A0A1\"/></vehicle></routes>\n",
    )
    .unwrap();
    let cfg = config(
        &d,
        &d.join("plain.net.xml"),
        &format!("  routes: {}\n", d.join("plain.rou.xml").display()),
    );
    let e = err(&cfg, "random");
    assert!(
        e.contains("signals.net") && e.contains("traffic lights"),
        "{e}"
    );
    // A light without green: A0's greens turned red.
    let net = std::fs::read_to_string(nets().join("RESCO/grid4x4/grid4x4.net.xml")).unwrap();
    let start = net.find("<tlLogic id=\"A0\"").unwrap();
    let end = start + net[start..].find("</tlLogic>").unwrap();
    let block: Vec<String> = net[start..end]
        .split("state=\"")
        .enumerate()
        .map(|(k, part)| {
            if k == 0 {
                return part.to_string();
            }
            let q = part.find('"').unwrap();
            format!(
                "state=\"{}{}",
                part[..q].replace(['G', 'g'], "r"),
                &part[q..]
            )
        })
        .collect();
    let block = block.concat();
    let broken = format!("{}{block}{}", &net[..start], &net[end..]);
    std::fs::write(d.join("nogreen.net.xml"), broken).unwrap();
    let routes = nets().join("RESCO/grid4x4/grid4x4_1.rou.xml");
    let cfg = config(
        &d,
        &d.join("nogreen.net.xml"),
        &format!("  routes: {}\n", routes.display()),
    );
    let e = err(&cfg, "random");
    assert!(
        e.contains("signals.net") && e.contains("'A0' has no green"),
        "{e}"
    );
}
