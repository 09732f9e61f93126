//! Synthetic runs and image checks shared by the plot tests.

use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Writes `dir/name/trace.csv` (a damped step to 0.8, a step disturbance at 0.3 s) and a
/// matching `summary.json`; `speed` scales the response rate so runs differ visibly.
pub fn write_run(dir: &Path, name: &str, controller: &str, speed: f64) -> PathBuf {
    let run_dir = dir.join(name);
    std::fs::create_dir_all(&run_dir).unwrap();
    let mut csv = String::from(
        "tick,t_s,reference,velocity,pressure,valve_area,command,disturbance,position,\
         shaft_torque_nm,hydraulic_power_w,pump_efficiency\n",
    );
    for tick in 0..600 {
        let t = tick as f64 * 1e-3;
        let disturbance = if t >= 0.3 { 0.75 } else { 0.0 };
        let envelope = (-speed * 20.0 * t).exp();
        let velocity = 0.8 * (1.0 - envelope * (speed * 40.0 * t).cos()) - 0.1 * disturbance;
        let pressure = 0.3 + 0.5 * disturbance + 0.2 * envelope;
        let command = 0.8 + 0.2 * disturbance;
        writeln!(
            csv,
            "{tick},{t},0.8,{velocity},{pressure},{command},{command},{disturbance},{},NaN,NaN,NaN",
            0.8 * t
        )
        .unwrap();
    }
    std::fs::write(run_dir.join("trace.csv"), csv).unwrap();
    let summary = serde_json::json!({
        "scenario": name,
        "fidelity": "linear",
        "controller": controller,
        "dt_s": 1e-3,
        "disturbance_onset_s": 0.3,
    });
    std::fs::write(run_dir.join("summary.json"), summary.to_string()).unwrap();
    run_dir
}

/// Width and height of a PNG file, after checking its signature and header chunk.
pub fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert!(
        bytes.len() > 1000,
        "{} is suspiciously small",
        path.display()
    );
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (be(16), be(20))
}

/// The contents of every `<text>` element of an SVG file, after checking the file is one
/// complete `<svg>` element.
pub fn svg_texts(path: &Path) -> Vec<String> {
    let svg = std::fs::read_to_string(path).unwrap();
    let trimmed = svg.trim();
    assert!(
        trimmed.starts_with("<svg"),
        "{} does not open with <svg",
        path.display()
    );
    assert!(
        trimmed.ends_with("</svg>"),
        "{} is not closed",
        path.display()
    );
    let texts: Vec<String> = svg
        .split("<text")
        .skip(1)
        .map(|element| {
            let body = &element[element.find('>').unwrap() + 1..];
            body[..body.find("</text>").unwrap()].trim().to_string()
        })
        .collect();
    assert!(!texts.is_empty(), "{} has no text", path.display());
    texts
}

/// Asserts that the SVG at `path` shows each of `expected` as a whole text element.
pub fn assert_svg_shows(path: &Path, expected: &[&str]) {
    let texts = svg_texts(path);
    for text in expected {
        assert!(
            texts.iter().any(|t| t == text),
            "{} lacks `{text}`",
            path.display()
        );
    }
}
