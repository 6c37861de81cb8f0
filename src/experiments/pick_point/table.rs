//! `pick_points.csv`: one row per candidate, written by a search and read back by
//! `--merge` (the text of every f64 round-trips bit for bit). `score` is what the search
//! ranks by (J_S, or E_grid_S with the grid objective). The last column (`clearance`, a
//! name kept for the files already written) is the certification status of
//! `super::certify` (quoted; empty for a shard, and for the grid objective without a
//! `[cell]`).

use super::infeasible::Category;
use super::search::Candidate;
use thiserror::Error;

/// A malformed `pick_points.csv` line.
#[derive(Debug, Error)]
#[error("{file}:{line}: {what}")]
pub struct TableError {
    pub file: String,
    pub line: usize,
    pub what: String,
}

/// `pick_points.csv` text.
pub fn candidates_csv(c: &[Candidate]) -> String {
    let mut s = String::from(
        "e,f,alpha,beta,x,y,z,feasible,reason,J_S,E_S,E_grid_S,score,worst_torque_ratio,clearance\n",
    );
    for x in c {
        let reason = x.reason.replace('"', "'");
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},\"{}\",{},{},{},{},{},\"{}\"\n",
            x.e,
            x.f,
            x.alpha,
            x.beta,
            x.point[0],
            x.point[1],
            x.point[2],
            x.feasible,
            reason,
            x.j_s,
            x.e_s,
            x.e_grid_s,
            x.score,
            x.worst_torque_ratio,
            x.clearance.replace('"', "'")
        ));
    }
    s
}

/// Parse `pick_points.csv` (as written by [`candidates_csv`]); errors name the line.
/// An infeasible candidate's category is recovered from its reason's text.
pub fn parse_candidates_csv(text: &str, file: &str) -> Result<Vec<Candidate>, TableError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let bad = |what: &str| TableError {
            file: file.to_string(),
            line: i + 1,
            what: what.to_string(),
        };
        // the reason is the only quoted field
        let q1 = line.find('"').ok_or_else(|| bad("missing quoted reason"))?;
        let q2 = line[q1 + 1..]
            .find('"')
            .map(|p| p + q1 + 1)
            .ok_or_else(|| bad("unterminated reason"))?;
        let head: Vec<&str> = line[..q1].trim_end_matches(',').split(',').collect();
        // the clearance status: the second quoted field, the last column
        let rest = &line[q2 + 1..];
        let (nums, clearance) = match rest.find('"') {
            Some(q3) if rest.ends_with('"') && rest.len() > q3 + 1 => {
                (&rest[..q3], rest[q3 + 1..rest.len() - 1].to_string())
            }
            _ => return Err(bad("missing quoted clearance status (15th column)")),
        };
        let tail: Vec<&str> = nums.trim_matches(',').split(',').collect();
        if head.len() != 8 || tail.len() != 5 {
            return Err(bad("expected 15 columns"));
        }
        let num = |s: &str| {
            s.trim()
                .parse::<f64>()
                .map_err(|_| bad(&format!("not a number: '{s}'")))
        };
        let int = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| bad(&format!("not an index: '{s}'")))
        };
        let feasible = head[7].trim() == "true";
        let reason = line[q1 + 1..q2].to_string();
        out.push(Candidate {
            e: int(head[0])?,
            f: int(head[1])?,
            alpha: num(head[2])?,
            beta: num(head[3])?,
            point: [num(head[4])?, num(head[5])?, num(head[6])?],
            feasible,
            category: (!feasible).then(|| Category::of_text(&reason)),
            reason,
            j_s: num(tail[0])?,
            e_s: num(tail[1])?,
            e_grid_s: num(tail[2])?,
            score: num(tail[3])?,
            worst_torque_ratio: num(tail[4])?,
            clearance,
        });
    }
    Ok(out)
}
