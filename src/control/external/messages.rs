//! The messages of the exec protocol (docs/controller-protocol.md): what gradbed sends
//! (`init`, `plan`, and `step`, whose keys are the read quantities of the one table,
//! [`crate::control::quantities::TABLE`]) and the parsing and checks of the answers
//! (`init`'s, and each step's: the pedals, or an acceleration or a force, the steering,
//! the signals).

use serde::Serialize;
use serde_json::Value;

use super::super::model::LongitudinalModel;
use super::super::quantities::{self, Request, Sample};

/// Characters of a bad answer quoted in the message.
const QUOTED_CHARS: usize = 200;

/// What is sent: `init`.
#[derive(Serialize)]
pub(super) struct InitMessage<'a> {
    #[serde(rename = "type")]
    pub(super) kind: &'static str,
    pub(super) protocol: u32,
    pub(super) controller: &'a str,
    pub(super) vehicle: VehicleSummary,
    pub(super) control_period_s: f64,
    pub(super) seed: u64,
    pub(super) step_timeout_s: f64,
}

/// The controller's model of the car, as sent in `init`.
#[derive(Serialize)]
pub(super) struct VehicleSummary {
    mass_kg: f64,
    wheel_radius_m: f64,
    rolling_resistance_coefficient: f64,
    gear_ratio: f64,
    driveline_efficiency: f64,
    max_drive_force_n: f64,
    max_brake_force_n: f64,
}

impl VehicleSummary {
    pub(super) fn new(m: &LongitudinalModel) -> Self {
        Self {
            mass_kg: m.mass_kg,
            wheel_radius_m: m.wheel_radius_m,
            rolling_resistance_coefficient: m.rolling_resistance,
            gear_ratio: m.driveline.gear_ratio,
            driveline_efficiency: m.driveline.efficiency,
            max_drive_force_n: m.max_drive_force_n(0.0),
            max_brake_force_n: m.max_brake_force_n(1.0),
        }
    }
}

/// What is sent: `plan`.
#[derive(Serialize)]
pub(super) struct PlanMessage {
    #[serde(rename = "type")]
    pub(super) kind: &'static str,
    pub(super) t_s: f64,
    pub(super) target_mps: f64,
    pub(super) horizon_s: f64,
    pub(super) reference_mps: f64,
}

/// Writes the `step` message of step `k` into `buf`: `type` and `step`, then every read
/// quantity of the table ([`super::quantities::TABLE`]) under its key, those sharing a
/// key (the wheels) as one list, `null` for what gradbed does not have (the plan
/// before the first) or is not a finite number.
pub(super) fn write_step(buf: &mut Vec<u8>, k: u64, sample: &Sample<'_>) {
    buf.extend_from_slice(br#"{"type":"step","step":"#);
    serde_json::to_writer(&mut *buf, &k).expect("a step index serializes");
    let mut reads = quantities::reads().peekable();
    while let Some(e) = reads.next() {
        if e.element.is_none_or(|i| i == 0) {
            buf.extend_from_slice(b",\"");
            buf.extend_from_slice(e.key.as_bytes());
            buf.extend_from_slice(b"\":");
            if e.element.is_some() {
                buf.push(b'[');
            }
        } else {
            buf.push(b',');
        }
        match e.read(sample) {
            Some(x) => serde_json::to_writer(&mut *buf, &x).expect("a number serializes"),
            None => buf.extend_from_slice(b"null"),
        }
        if e.element.is_some() && reads.peek().is_none_or(|next| next.key != e.key) {
            buf.push(b']');
        }
    }
    buf.push(b'}');
}
/// The start of `line`, for a message.
pub(super) fn quote(line: &str) -> String {
    if line.chars().count() <= QUOTED_CHARS {
        line.to_owned()
    } else {
        format!("{}...", line.chars().take(QUOTED_CHARS).collect::<String>())
    }
}

/// JSON has no NaN or infinities, but some encoders write them (Python's `json` writes
/// `NaN`, `Infinity`, `-Infinity`): outside strings, these become the strings `"NaN"`,
/// `"Infinity"`, `"-Infinity"`, so the answer parses and the value is named.
fn quote_non_finite(line: &str) -> std::borrow::Cow<'_, str> {
    if !(line.contains("NaN") || line.contains("Infinity")) {
        return line.into();
    }
    let mut out = String::with_capacity(line.len() + 8);
    let (mut in_string, mut escaped) = (false, false);
    let mut rest = line;
    while let Some(c) = rest.chars().next() {
        if in_string {
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == '"' {
                in_string = false;
            }
        } else if c == '"' {
            in_string = true;
        } else if let Some(token) = ["-Infinity", "Infinity", "NaN"]
            .into_iter()
            .find(|t| rest.starts_with(t))
        {
            out.push('"');
            out.push_str(token);
            out.push('"');
            rest = &rest[token.len()..];
            continue;
        }
        out.push(c);
        rest = &rest[c.len_utf8()..];
    }
    out.into()
}

/// The value as the message shows it (a non-finite number quoted by
/// [`quote_non_finite`] shows as it was sent).
fn show(v: &Value) -> String {
    match v {
        Value::String(s) if ["NaN", "Infinity", "-Infinity"].contains(&s.as_str()) => s.clone(),
        other => other.to_string(),
    }
}

fn parse_object(line: &str) -> Result<serde_json::Map<String, Value>, String> {
    match serde_json::from_str::<Value>(&quote_non_finite(line)) {
        Ok(Value::Object(map)) => Ok(map),
        Ok(other) => Err(format!("not a JSON object but {}", show(&other))),
        Err(e) => Err(format!("not JSON ({e})")),
    }
}

/// The answer to `init`: `{"ok": true}`, with the names of the signals the step
/// answers will carry (`"signals": ["name", ...]`), if any.
pub(super) fn parse_init_answer(line: &str) -> Result<Vec<String>, String> {
    let map = parse_object(line)?;
    if let Some(key) = map.keys().find(|k| !["ok", "signals", "error"].contains(&k.as_str())) {
        return Err(format!(
            "unknown key `{key}` (an init answer has `ok` and optional `signals`)"
        ));
    }
    match map.get("ok") {
        Some(Value::Bool(true)) => {}
        Some(Value::Bool(false)) => {
            let why = map.get("error").map_or("no reason given".to_owned(), show);
            return Err(format!("the process refused the init: {why}"));
        }
        Some(other) => return Err(format!("ok = {}: must be true", show(other))),
        None => return Err("`ok` is missing (the init answer is {\"ok\": true})".to_owned()),
    }
    let mut names: Vec<String> = Vec::new();
    match map.get("signals") {
        None => {}
        Some(Value::Array(items)) => {
            for item in items {
                let Value::String(name) = item else {
                    return Err(format!("signal name {}: must be a string", show(item)));
                };
                let valid =
                    !name.is_empty() && name.len() <= 64 && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
                if !valid {
                    return Err(format!("signal name `{name}`: must be 1 to 64 of A-Z, a-z, 0-9 and _"));
                }
                if names.contains(name) {
                    return Err(format!("signal name `{name}` is listed twice"));
                }
                names.push(name.clone());
            }
        }
        Some(other) => return Err(format!("signals = {}: must be a list of names", show(other))),
    }
    Ok(names)
}

/// The command `c`'s value in the answer, if given: a number [`quantities::Command::accepts`].
fn commanded(map: &serde_json::Map<String, Value>, c: quantities::Command) -> Result<Option<f64>, String> {
    let (key, allowed) = (c.name(), c.allowed());
    match map.get(key) {
        None => Ok(None),
        Some(Value::Number(n)) => match n.as_f64() {
            Some(x) if c.accepts(x) => Ok(Some(x)),
            _ => Err(format!("{key} = {n}: out of range, must be {allowed}")),
        },
        Some(v @ Value::String(s)) if ["NaN", "Infinity", "-Infinity"].contains(&s.as_str()) => {
            Err(format!("{key} = {}: not a finite number, must be {allowed}", show(v)))
        }
        Some(Value::Null) => Err(format!(
            "{key} = null: must be a number {allowed} (some encoders write NaN as null)"
        )),
        Some(other) => Err(format!("{key} = {}: must be a number {allowed}", show(other))),
    }
}

/// The answer to a step: the command (the pedals, or an acceleration or a force; the
/// optional steering angle), and the declared signals' values into `values` (a signal
/// not given is NaN).
pub(super) fn parse_step_answer(line: &str, names: &[String], values: &mut [f64]) -> Result<Request, String> {
    let map = parse_object(line)?;
    if let Some(key) = map
        .keys()
        .find(|k| k.as_str() != "signals" && quantities::Command::from_name(k).is_none())
    {
        return Err(format!(
            "unknown key `{key}` (a step answer has `pedal` and `brake`, or `accel_mps2`, or `force_n`; optional `steer_rad` and optional `signals`)"
        ));
    }
    let mut given = Vec::with_capacity(3);
    for c in quantities::Command::ALL {
        if let Some(x) = commanded(&map, c)? {
            given.push((c, x));
        }
    }
    // Without a requested acceleration or force, both pedals are required.
    if !given
        .iter()
        .any(|(c, _)| matches!(c, quantities::Command::AccelMps2 | quantities::Command::ForceN))
    {
        for c in [quantities::Command::Pedal, quantities::Command::Brake] {
            if !map.contains_key(c.name()) {
                return Err(format!(
                    "`{}` is missing (a step answer is {{\"pedal\": p, \"brake\": b}}, or {{\"accel_mps2\": a}}, or {{\"force_n\": f}})",
                    c.name()
                ));
            }
        }
    }
    let request = Request::from_commands(&given)?;
    values.fill(f64::NAN);
    match map.get("signals") {
        None => {}
        Some(Value::Object(signals)) => {
            for (name, v) in signals {
                let Some(i) = names.iter().position(|n| n == name) else {
                    return Err(format!(
                        "signal `{name}` was not declared in the init answer (declared: {})",
                        if names.is_empty() {
                            "none".to_owned()
                        } else {
                            names.join(", ")
                        }
                    ));
                };
                values[i] = match v {
                    Value::Number(n) => n.as_f64().unwrap_or(f64::NAN),
                    Value::Null => f64::NAN,
                    Value::String(s) if s == "NaN" => f64::NAN,
                    Value::String(s) if s == "Infinity" => f64::INFINITY,
                    Value::String(s) if s == "-Infinity" => f64::NEG_INFINITY,
                    other => return Err(format!("signal {name} = {}: must be a number", show(other))),
                };
            }
        }
        Some(other) => return Err(format!("signals = {}: must be an object of numbers", show(other))),
    }
    Ok(request)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::Measurements;
    use crate::plan::Plan;

    use crate::types::PedalCommand;

    /// The pedals of a request that must be pedals.
    fn pedals(r: Request) -> PedalCommand {
        match r {
            Request::Pedals(p) => p,
            other => panic!("not pedals: {other:?}"),
        }
    }

    #[test]
    fn step_answers_are_checked() {
        let names = vec!["e_mps".to_owned()];
        let mut v = vec![0.0];
        let ok =
            pedals(parse_step_answer(r#"{"pedal":0.25,"brake":0,"signals":{"e_mps":1.5}}"#, &names, &mut v).unwrap());
        assert_eq!((ok.pedal, ok.brake, ok.steer_rad, v[0]), (0.25, 0.0, 0.0, 1.5));
        let steer = pedals(parse_step_answer(r#"{"pedal":0,"brake":0,"steer_rad":-0.1}"#, &names, &mut v).unwrap());
        assert_eq!(steer.steer_rad, -0.1);
        parse_step_answer(r#"{"pedal":0.25,"brake":0}"#, &names, &mut v).unwrap();
        assert!(v[0].is_nan());
        let mut err = |line: &str| parse_step_answer(line, &names, &mut v).unwrap_err();
        assert!(err(r#"{"pedal": NaN, "brake": 0.0}"#).contains("pedal = NaN: not a finite number"));
        assert!(err(r#"{"pedal": 0, "brake": -Infinity}"#).contains("brake = -Infinity"));
        assert!(err(r#"{"pedal": 1.5, "brake": 0}"#).contains("pedal = 1.5: out of range"));
        assert!(err(r#"{"pedal": null, "brake": 0}"#).contains("pedal = null"));
        assert!(err(r#"{"pedal": 0}"#).contains("`brake` is missing"));
        assert!(err(r#"{"pedal": 0, "brake": 0, "brak": 1}"#).contains("unknown key `brak`"));
        assert!(err(r#"{"pedal": 0, "brake": 0, "steer_rad": 2.0}"#).contains("steer_rad = 2.0: out of range"));
        assert!(err(r#"{"pedal": 0, "brake": 0, "steer_rad": NaN}"#).contains("steer_rad = "));
        assert!(err("hello").contains("not JSON"));
        assert!(err("[1]").contains("not a JSON object"));
        assert!(err(r#"{"pedal":0,"brake":0,"signals":{"x":1}}"#).contains("not declared"));
        // A string holding the letters NaN is not touched.
        assert_eq!(quote_non_finite(r#"{"a":"NaN"}"#), r#"{"a":"NaN"}"#);
        assert_eq!(
            quote_non_finite(r#"{"a":NaN,"b":"x\"NaN"}"#),
            r#"{"a":"NaN","b":"x\"NaN"}"#
        );
    }

    /// Every command of the table is a step answer's key: an acceleration or a force
    /// instead of the pedals, the steering with any; one form only.
    #[test]
    fn a_step_answer_may_give_every_command_of_the_table() {
        let mut v = Vec::new();
        let mut parse = |line: &str| parse_step_answer(line, &[], &mut v);
        for c in quantities::Command::ALL {
            let line = match c {
                quantities::Command::Pedal | quantities::Command::Brake => {
                    format!(r#"{{"pedal":0,"brake":0,"{}":0.5}}"#, c.name())
                }
                quantities::Command::SteerRad => r#"{"force_n":10,"steer_rad":0.5}"#.to_owned(),
                _ => format!(r#"{{"{}":0.5}}"#, c.name()),
            };
            // A duplicate key is the last one's value (serde_json's maps).
            assert!(parse(&line).is_ok(), "{}: {line}", c.name());
        }
        assert_eq!(
            parse(r#"{"accel_mps2":-1.5,"steer_rad":0.1}"#).unwrap(),
            Request::AccelMps2 {
                accel_mps2: -1.5,
                steer_rad: 0.1
            }
        );
        assert_eq!(
            parse(r#"{"force_n":300}"#).unwrap(),
            Request::ForceN {
                force_n: 300.0,
                steer_rad: 0.0
            }
        );
        assert!(parse(r#"{"pedal":0,"brake":0,"force_n":3}"#)
            .unwrap_err()
            .contains("exactly one of the three"));
        assert!(parse(r#"{"accel_mps2":NaN}"#)
            .unwrap_err()
            .contains("accel_mps2 = NaN: not a finite number"));
        assert!(parse(r#"{"steer_rad":0.1}"#)
            .unwrap_err()
            .contains("`pedal` is missing"));
    }

    /// The step message holds every read quantity of the table, under its key (the
    /// wheels as lists), the plan `null` before the first.
    #[test]
    fn the_step_message_holds_every_read_quantity_of_the_table() {
        let m = Measurements {
            t_s: 0.5,
            speed_mps: 3.0,
            wheel_speeds_radps: [1.0, 2.0, 3.0, 4.0],
            slip: [0.1, 0.2, 0.3, 0.4],
            roll_rad: 0.01,
            ..Default::default()
        };
        let plan = Plan {
            issued_s: 0.0,
            target_mps: 4.0,
            horizon_s: 2.0,
            reference_mps: 3.0,
        };
        let mut buf = Vec::new();
        write_step(
            &mut buf,
            7,
            &Sample {
                m: &m,
                dt_s: 0.01,
                plan: Some((plan, 0.5)),
            },
        );
        let msg: serde_json::Map<String, Value> = serde_json::from_slice(&buf).unwrap();
        assert_eq!(msg["type"], "step");
        assert_eq!(msg["step"], 7);
        for e in quantities::reads() {
            let value = match e.element {
                None => msg[e.key].as_f64(),
                Some(i) => msg[e.key][i].as_f64(),
            };
            let expected = e.read(&Sample {
                m: &m,
                dt_s: 0.01,
                plan: Some((plan, 0.5)),
            });
            assert_eq!(value, expected, "{}", e.name);
        }
        assert_eq!(msg["wheel_speeds_radps"], serde_json::json!([1.0, 2.0, 3.0, 4.0]));
        assert_eq!(msg["plan_elapsed_s"], 0.5);
        buf.clear();
        write_step(
            &mut buf,
            0,
            &Sample {
                m: &m,
                dt_s: 0.01,
                plan: None,
            },
        );
        let msg: serde_json::Map<String, Value> = serde_json::from_slice(&buf).unwrap();
        assert!(msg["reference_mps"].is_null() && msg["plan_target_mps"].is_null());
    }

    #[test]
    fn init_answers_are_checked() {
        assert_eq!(parse_init_answer(r#"{"ok":true}"#).unwrap(), Vec::<String>::new());
        assert_eq!(
            parse_init_answer(r#"{"ok":true,"signals":["a","b_1"]}"#).unwrap(),
            ["a", "b_1"]
        );
        assert!(parse_init_answer(r#"{"ok":false,"error":"no"}"#)
            .unwrap_err()
            .contains("refused"));
        assert!(parse_init_answer(r#"{"ok":true,"signals":["a b"]}"#)
            .unwrap_err()
            .contains("must be"));
        assert!(parse_init_answer(r#"{"ok":true,"signals":["a","a"]}"#)
            .unwrap_err()
            .contains("twice"));
        assert!(parse_init_answer(r#"{}"#).unwrap_err().contains("missing"));
    }
}
