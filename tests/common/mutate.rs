//! The mutation suite's mutators (tests/mutation.rs, tests/mutation_inputs.rs): seeded,
//! one mutation (or two) of a text, returned with what was done so that a failure names
//! it.

use palletizer_energy::rng::SplitMix64;

/// Values a mutation puts in place of a value.
pub const VALUES: [&str; 24] = [
    "-1",
    "0",
    "1",
    "-0.0",
    "1e-300",
    "1e9",
    "1e300",
    "-1e300",
    "nan",
    "inf",
    "-inf",
    "99999999999",
    "-99999999999",
    "2000",
    "0.5",
    "\"x\"",
    "\"\"",
    "true",
    "[]",
    "[1.0]",
    "[nan, 0.0, 0.0]",
    "[1e9, 1e9, 1e9]",
    "[1.0, 2.0, 3.0, 4.0, 5.0]",
    "{ }",
];

/// Numbers (and not-numbers) a mutation puts in place of a number in a data file.
pub const NUMBERS: [&str; 12] = [
    "-1", "0", "nan", "NaN", "inf", "-inf", "1e300", "-1e300", "1e-300", "x", "", "1,2",
];

/// A uniform index below `n` (n >= 1).
pub fn pick(rng: &mut SplitMix64, n: usize) -> usize {
    (rng.range(0.0, n as f64) as usize).min(n - 1)
}

/// One mutation of a TOML text: a value replaced, a line dropped or doubled, or an
/// unknown key added. Returns the text and what was done.
pub fn mutate_toml(text: &str, rng: &mut SplitMix64) -> (String, String) {
    mutate_toml_with(text, rng, &VALUES)
}

/// [`VALUES`] without those that are valid but large (2000: a duration or a grid size
/// within the documented limits, i.e. a long run, not a bad one): the values of the
/// runs, whose work per case must stay small.
pub fn small_values() -> Vec<&'static str> {
    VALUES.iter().copied().filter(|v| *v != "2000").collect()
}

/// [`mutate_toml`] with the replacement values `values`.
pub fn mutate_toml_with(text: &str, rng: &mut SplitMix64, values: &[&str]) -> (String, String) {
    let lines: Vec<&str> = text.lines().collect();
    let keyed: Vec<usize> = (0..lines.len())
        .filter(|&i| {
            let l = lines[i].trim_start();
            !l.starts_with('#') && l.contains(" = ")
        })
        .collect();
    let i = keyed[pick(rng, keyed.len())];
    let op = pick(rng, 10);
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let what = match op {
        0 => {
            out.remove(i);
            format!("drop line {}: {}", i + 1, lines[i])
        }
        1 => {
            out.insert(i, lines[i].to_string());
            format!("double line {}: {}", i + 1, lines[i])
        }
        2 => {
            out.insert(i + 1, "unknown_key = 1".to_string());
            format!("unknown key after line {}", i + 1)
        }
        _ => {
            let (k, _) = lines[i].split_once(" = ").unwrap();
            let v = values[pick(rng, values.len())];
            out[i] = format!("{k} = {v}");
            format!("line {}: {} -> {v}", i + 1, lines[i])
        }
    };
    (out.join("\n") + "\n", what)
}

/// A plausible mutation of a TOML text: one number (or every number of one array of
/// numbers) scaled by 0.5, 0.9, 1.1, 1.5, 2 or -1 (integers rounded), so that the
/// mutant is often valid and runs, with at most twice the work.
pub fn scale_toml_number(text: &str, rng: &mut SplitMix64) -> (String, String) {
    let lines: Vec<&str> = text.lines().collect();
    let scale_value = |v: &str, f: f64| -> Option<String> {
        let v = v.split('#').next().unwrap().trim();
        let one = |x: &str| -> Option<String> {
            let x = x.trim();
            if let Ok(i) = x.parse::<i64>() {
                Some(((i as f64 * f).round() as i64).to_string())
            } else {
                x.parse::<f64>().ok().map(|y| format!("{:?}", y * f))
            }
        };
        if let Some(inner) = v.strip_prefix('[').and_then(|w| w.strip_suffix(']')) {
            let xs: Option<Vec<String>> = inner.split(',').map(one).collect();
            xs.map(|xs| format!("[{}]", xs.join(", ")))
        } else {
            one(v)
        }
    };
    let numeric: Vec<usize> = (0..lines.len())
        .filter(|&i| {
            let l = lines[i].trim_start();
            !l.starts_with('#')
                && l.split_once(" = ")
                    .is_some_and(|(_, v)| scale_value(v, 1.0).is_some())
        })
        .collect();
    let i = numeric[pick(rng, numeric.len())];
    let f = [0.5, 0.9, 1.1, 1.5, 2.0, -1.0][pick(rng, 6)];
    let (k, v) = lines[i].split_once(" = ").unwrap();
    let new = scale_value(v, f).unwrap();
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    out[i] = format!("{k} = {new}");
    (
        out.join("\n") + "\n",
        format!("line {}: {} -> x {f}: {new}", i + 1, lines[i]),
    )
}

/// One mutation of an XML text: a number in an attribute replaced.
pub fn mutate_xml(text: &str, rng: &mut SplitMix64) -> (String, String) {
    // the positions of numbers inside attribute values
    let b = text.as_bytes();
    let mut starts = Vec::new();
    let mut in_attr = false;
    for i in 0..b.len() {
        if b[i] == b'"' {
            in_attr = !in_attr;
        } else if in_attr
            && (b[i].is_ascii_digit() || b[i] == b'-')
            && i > 0
            && (b[i - 1] == b'"' || b[i - 1] == b' ')
        {
            starts.push(i);
        }
    }
    let s = starts[pick(rng, starts.len())];
    let e = s + b[s..]
        .iter()
        .position(|c| *c == b' ' || *c == b'"')
        .unwrap();
    let v = ["-1", "0", "nan", "inf", "1e300", "-1e300", "1e-300", "x"][pick(rng, 8)];
    let out = format!("{}{v}{}", &text[..s], &text[e..]);
    (out, format!("byte {s}: {} -> {v}", &text[s..e]))
}

/// The value of attribute `attr` in the element starting at byte `at`, with its byte
/// range.
fn attribute(text: &str, at: usize, attr: &str) -> Option<(usize, usize)> {
    let end = at + text[at..].find('>')?;
    let key = format!("{attr}=\"");
    let s = at + text[at..end].find(&key)? + key.len();
    let e = s + text[s..].find('"')?;
    Some((s, e))
}

/// Byte offsets of every `<tag ` element.
fn elements(text: &str, tag: &str) -> Vec<usize> {
    let open = format!("<{tag} ");
    text.match_indices(&open).map(|(i, _)| i).collect()
}

/// `text` with bytes `s..e` replaced by `v`.
fn splice(text: &str, s: usize, e: usize, v: &str) -> String {
    format!("{}{v}{}", &text[..s], &text[e..])
}

/// The value of attribute `attr` of a random `<tag>` element replaced by `v`; None if
/// there is none.
fn set_attr(
    text: &str,
    rng: &mut SplitMix64,
    tag: &str,
    attr: &str,
    v: &str,
) -> Option<(String, String)> {
    let at: Vec<(usize, (usize, usize))> = elements(text, tag)
        .into_iter()
        .filter_map(|i| attribute(text, i, attr).map(|r| (i, r)))
        .collect();
    if at.is_empty() {
        return None;
    }
    let (_, (s, e)) = at[pick(rng, at.len())];
    Some((
        splice(text, s, e, v),
        format!("<{tag} {attr}=\"{}\"> -> \"{v}\"", &text[s..e]),
    ))
}

/// Names of the links or joints (`tag`) in definition order.
pub fn names(text: &str, tag: &str) -> Vec<String> {
    elements(text, tag)
        .into_iter()
        .filter_map(|i| attribute(text, i, "name").map(|(s, e)| text[s..e].to_string()))
        .collect()
}

/// One structural mutation of a URDF text (issue 13): a missing inertial, a negative
/// mass, an inertia that breaks the triangle inequality or is not positive definite, a
/// mimic of an unknown joint or of itself, a cycle or a second parent, duplicate link
/// or joint names, a dangling link reference, an unknown joint type, a zero or
/// non-finite axis, a missing limit, huge and NaN values in origins, masses, inertias
/// and mimic factors, a truncated file.
pub fn mutate_urdf_structure(text: &str, rng: &mut SplitMix64) -> (String, String) {
    for _ in 0..100 {
        let op = pick(rng, 16);
        if let Some(m) = urdf_op(text, rng, op) {
            return m;
        }
    }
    unreachable!("no structural mutation applies")
}

fn urdf_op(text: &str, rng: &mut SplitMix64, op: usize) -> Option<(String, String)> {
    let huge = ["nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "1e154"];
    let links = names(text, "link");
    let joints = names(text, "joint");
    match op {
        0 => {
            // a missing inertial
            let at = text
                .match_indices("<inertial>")
                .map(|(i, _)| i)
                .collect::<Vec<_>>();
            let s = *at.get(pick(rng, at.len().max(1)))?;
            let e = s + text[s..].find("</inertial>")? + "</inertial>".len();
            Some((
                splice(text, s, e, ""),
                format!("inertial at byte {s} removed"),
            ))
        }
        1 => {
            let v = ["-1", "-0.001", "0", "-1e300", "nan", "1e300"][pick(rng, 6)];
            set_attr(text, rng, "mass", "value", v)
        }
        2 => {
            // an inertia breaking the triangle inequality, or not positive definite
            let at = elements(text, "inertia");
            let s = *at.get(pick(rng, at.len().max(1)))?;
            let e = s + text[s..].find("/>")? + 2;
            let bad = [
                r#"<inertia ixx="10" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>"#,
                r#"<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="2.5"/>"#,
                r#"<inertia ixx="1" ixy="5" ixz="0" iyy="1" iyz="0" izz="1"/>"#,
                r#"<inertia ixx="-1" ixy="0" ixz="0" iyy="-1" iyz="0" izz="-1"/>"#,
                r#"<inertia ixx="nan" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>"#,
                r#"<inertia ixx="1e300" ixy="0" ixz="0" iyy="1e300" iyz="0" izz="1e300"/>"#,
            ][pick(rng, 6)];
            Some((
                splice(text, s, e, bad),
                format!("inertia at byte {s} -> {bad}"),
            ))
        }
        3 => {
            // a mimic of an unknown joint, of itself, or of a fixed joint
            let v = ["no_such_joint", "", "tcp_joint", "payload_joint"][pick(rng, 4)];
            set_attr(text, rng, "mimic", "joint", v)
        }
        4 => {
            // a cycle or a second parent: a joint's parent or child link changed to
            // another link of the tree
            let tag = ["parent", "child"][pick(rng, 2)];
            let l = &links[pick(rng, links.len())];
            set_attr(text, rng, tag, "link", l)
        }
        5 => {
            // duplicate link name
            let l = &links[pick(rng, links.len())];
            set_attr(text, rng, "link", "name", l)
        }
        6 => {
            // duplicate joint name
            let j = &joints[pick(rng, joints.len())];
            set_attr(text, rng, "joint", "name", j)
        }
        7 => {
            let tag = ["parent", "child"][pick(rng, 2)];
            set_attr(text, rng, tag, "link", "no_such_link")
        }
        8 => {
            let v = [
                "prismatic",
                "continuous",
                "floating",
                "planar",
                "bogus",
                "fixed",
            ];
            let k = pick(rng, v.len());
            set_attr(text, rng, "joint", "type", v[k])
        }
        9 => {
            let v = [
                "0 0 0",
                "nan 0 0",
                "1e300 0 0",
                "1 1",
                "x y z",
                "1e-300 0 0",
            ];
            let k = pick(rng, v.len());
            set_attr(text, rng, "axis", "xyz", v[k])
        }
        10 => {
            // a missing limit, or one with lower > upper
            let at = elements(text, "limit");
            let s = *at.get(pick(rng, at.len().max(1)))?;
            let e = s + text[s..].find("/>")? + 2;
            let v = [
                "",
                r#"<limit lower="1" upper="-1" effort="1" velocity="1"/>"#,
            ];
            let v = v[pick(rng, 2)];
            Some((splice(text, s, e, v), format!("limit at byte {s} -> '{v}'")))
        }
        11 => {
            let attr = ["xyz", "rpy"][pick(rng, 2)];
            let h = huge[pick(rng, huge.len())];
            let v = [format!("{h} 0 0"), format!("0 0 {h}")][pick(rng, 2)].clone();
            set_attr(text, rng, "origin", attr, &v)
        }
        12 => {
            // truncated
            let cut = pick(rng, text.len());
            let cut = (0..=cut).rev().find(|&c| text.is_char_boundary(c))?;
            Some((text[..cut].to_string(), format!("truncated at byte {cut}")))
        }
        13 => {
            // a link removed (its joints dangle)
            let at = elements(text, "link");
            let s = *at.get(pick(rng, at.len().max(1)))?;
            let e = s + text[s..].find("</link>")? + "</link>".len();
            Some((splice(text, s, e, ""), format!("link at byte {s} removed")))
        }
        14 => {
            let attr = ["multiplier", "offset"][pick(rng, 2)];
            let v = ["0", "nan", "1e300", "-1e300", "inf", "1e-300"][pick(rng, 6)];
            set_attr(text, rng, "mimic", attr, v)
        }
        _ => {
            // two of the above
            let (a, b) = (pick(rng, 15), pick(rng, 15));
            let (t1, w1) = urdf_op(text, rng, a)?;
            let (t2, w2) = urdf_op(&t1, rng, b)?;
            Some((t2, format!("{w1}; then {w2}")))
        }
    }
}

/// One mutation of a CSV text (header and rows): a cell replaced, a row dropped,
/// doubled or swapped with the next, a cell added or removed, the header changed, the
/// file truncated or emptied.
pub fn mutate_csv(text: &str, rng: &mut SplitMix64) -> (String, String) {
    let lines: Vec<&str> = text.lines().collect();
    let data: Vec<usize> = (0..lines.len())
        .filter(|&i| !lines[i].starts_with('#') && !lines[i].trim().is_empty())
        .collect();
    let header = data[0];
    let rows = &data[1..];
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let r = rows[pick(rng, rows.len())];
    let cells: Vec<&str> = lines[r].split(',').collect();
    let c = pick(rng, cells.len());
    let what = match pick(rng, 12) {
        0..=3 => {
            let v = NUMBERS[pick(rng, NUMBERS.len())];
            let mut cs: Vec<String> = cells.iter().map(|s| s.to_string()).collect();
            cs[c] = v.to_string();
            out[r] = cs.join(",");
            format!("line {} column {}: {} -> '{v}'", r + 1, c + 1, cells[c])
        }
        4 => {
            out.remove(r);
            format!("line {} dropped", r + 1)
        }
        5 => {
            out.insert(r, lines[r].to_string());
            format!("line {} doubled", r + 1)
        }
        6 => {
            let k = (r + 1).min(lines.len() - 1);
            out.swap(r, k);
            format!("lines {} and {} swapped", r + 1, k + 1)
        }
        7 => {
            out[r] = if pick(rng, 2) == 0 {
                format!("{},0", lines[r])
            } else {
                cells[..cells.len() - 1].join(",")
            };
            format!("line {}: a cell added or removed", r + 1)
        }
        8 => {
            let head: Vec<&str> = lines[header].split(',').collect();
            let k = pick(rng, head.len());
            let v = ["bogus", "t", "theta1", "", "dtheta9", "tau1"][pick(rng, 6)];
            let mut hs: Vec<String> = head.iter().map(|s| s.to_string()).collect();
            hs[k] = v.to_string();
            out[header] = hs.join(",");
            format!("header column {}: {} -> '{v}'", k + 1, head[k])
        }
        9 => {
            out.truncate(header + 1 + pick(rng, 4));
            format!("cut after {} lines", out.len())
        }
        10 => {
            out.clear();
            "emptied".to_string()
        }
        _ => {
            let cut = pick(rng, text.len());
            let cut = (0..=cut).rev().find(|&c| text.is_char_boundary(c)).unwrap();
            return (text[..cut].to_string(), format!("truncated at byte {cut}"));
        }
    };
    (out.join("\n") + "\n", what)
}

/// One mutation of a JSON text: a number replaced (by a number, a string, null or a
/// list), a key renamed, or the text truncated.
pub fn mutate_json(text: &str, rng: &mut SplitMix64) -> (String, String) {
    let b = text.as_bytes();
    match pick(rng, 6) {
        0..=2 => {
            let starts: Vec<usize> = (1..b.len())
                .filter(|&i| {
                    (b[i].is_ascii_digit() || b[i] == b'-')
                        && matches!(b[i - 1], b':' | b'[' | b',' | b' ')
                })
                .collect();
            let s = starts[pick(rng, starts.len())];
            let e = s + b[s..]
                .iter()
                .position(|c| matches!(c, b',' | b']' | b'}' | b' ' | b'\n'))
                .unwrap_or(b.len() - s);
            let v = [
                "-1", "0", "1e300", "-1e300", "1e999", "\"x\"", "null", "[]", "1e-300",
            ];
            let v = v[pick(rng, v.len())];
            (
                splice(text, s, e, v),
                format!("byte {s}: {} -> {v}", &text[s..e]),
            )
        }
        3 | 4 => {
            let keys = [
                "\"joint_names\"",
                "\"points\"",
                "\"positions\"",
                "\"velocities\"",
                "\"accelerations\"",
                "\"time_from_start\"",
                "\"sec\"",
                "\"nanosec\"",
            ];
            let k = keys[pick(rng, keys.len())];
            let v = ["\"bogus\"", "\"positions\"", "\"sec\""][pick(rng, 3)];
            let hits: Vec<usize> = text.match_indices(k).map(|(i, _)| i).collect();
            if hits.is_empty() {
                return (text.to_string(), "unchanged".into());
            }
            let s = hits[pick(rng, hits.len())];
            (
                splice(text, s, s + k.len(), v),
                format!("key {k} at byte {s} -> {v}"),
            )
        }
        _ => {
            let cut = pick(rng, text.len());
            (text[..cut].to_string(), format!("truncated at byte {cut}"))
        }
    }
}
