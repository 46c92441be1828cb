//! The web pages: the leaderboard, an entrant's page (rating over time, head-to-head table,
//! its matches) and links to every match's replay in the evaluator's HTML viewer. Plain HTML
//! with inline SVG, no script.

use std::collections::BTreeMap;
use std::fmt::Write;

use crate::store::Match;
use crate::views::{Detail, Standing};

const STYLE: &str = "body{font-family:system-ui,sans-serif;margin:2em;color:#222}\
table{border-collapse:collapse;margin:1em 0}td,th{padding:.3em .7em;border-bottom:1px solid #ddd;\
text-align:right}td:nth-child(2),th:nth-child(2){text-align:left}a{color:#1565c0}\
.muted{color:#888}h1 small{font-weight:normal;color:#666;font-size:55%}";

/// Escapes text for HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn shell(title: &str, body: &str) -> String {
    format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style>\
         </head><body>{body}</body></html>",
        esc(title)
    )
}

fn name_of(names: &BTreeMap<i64, String>, id: i64) -> String {
    names.get(&id).cloned().unwrap_or_else(|| format!("#{id}"))
}

fn result_cell(m: &Match) -> String {
    match (m.state.as_str(), &m.forfeit, m.home_goals, m.away_goals) {
        ("done", Some(side), _, _) => format!("forfeit ({side})"),
        ("done", None, Some(h), Some(a)) => format!("{h} – {a}"),
        (s, _, _, _) => s.to_string(),
    }
}

fn matches_table(ms: &[Match], names: &BTreeMap<i64, String>) -> String {
    let mut t = String::from(
        "<table><tr><th>match</th><th>home – away</th><th>result</th><th>replay</th></tr>",
    );
    for m in ms {
        let replay = match &m.replay {
            Some(_) => format!("<a href=\"/matches/{}/replay.html\">watch</a>", m.id),
            None => format!(
                "<span class=\"muted\">{}</span>",
                esc(m.note.as_deref().unwrap_or("–"))
            ),
        };
        let _ = write!(
            t,
            "<tr><td>{}</td><td><a href=\"/entrants/{}\">{}</a> – <a href=\"/entrants/{}\">{}</a></td>\
             <td>{}</td><td>{replay}</td></tr>",
            m.id,
            m.home,
            esc(&name_of(names, m.home)),
            m.away,
            esc(&name_of(names, m.away)),
            result_cell(m)
        );
    }
    t.push_str("</table>");
    t
}

/// The leaderboard: every entrant by rating with its record, then the latest matches.
pub fn leaderboard(s: &[Standing], recent: &[Match], names: &BTreeMap<i64, String>) -> String {
    let mut b = String::from(
        "<h1>Robot soccer ladder <small>Glicko-2 rating ± deviation</small></h1>\
         <table><tr><th>#</th><th>entrant</th><th>kind</th><th>rating</th><th>games</th><th>W</th>\
         <th>D</th><th>L</th><th>goals</th><th>score-concede</th></tr>",
    );
    for x in s {
        let e = &x.entrant;
        let _ = write!(
            b,
            "<tr><td>{}</td><td><a href=\"/entrants/{}\">{}</a>{}</td><td>{}</td><td>{:.0} ± {:.0}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}–{}</td><td>{:.3}</td></tr>",
            x.rank,
            e.id,
            esc(&e.name),
            if e.active { "" } else { " <span class=\"muted\">(inactive)</span>" },
            esc(&e.kind),
            e.rating,
            e.rd,
            e.games,
            e.wins,
            e.draws,
            e.losses,
            e.goals_for,
            e.goals_against,
            x.score_concede_rate
        );
    }
    b.push_str("</table><h2>Latest matches</h2>");
    b.push_str(&matches_table(recent, names));
    shell("Robot soccer ladder", &b)
}

/// The rating after each match as a line with its ±deviation band (inline SVG).
pub fn rating_plot(d: &Detail) -> String {
    let (w, h, pad) = (640.0, 240.0, 40.0);
    let pts = &d.history;
    if pts.is_empty() {
        return "<p class=\"muted\">no finished match yet</p>".into();
    }
    let lo = pts
        .iter()
        .map(|p| p.rating - p.rd)
        .fold(f64::MAX, f64::min)
        .min(1500.0 - 350.0);
    let hi = pts
        .iter()
        .map(|p| p.rating + p.rd)
        .fold(f64::MIN, f64::max)
        .max(1500.0 + 350.0);
    let n = pts.len().max(2) as f64 - 1.0;
    let x = |i: usize| pad + (w - 2.0 * pad) * (i as f64 + 1.0) / (n + 1.0);
    let y = |r: f64| h - pad - (h - 2.0 * pad) * (r - lo) / (hi - lo);
    let mut band = String::new();
    for (i, p) in pts.iter().enumerate() {
        let _ = write!(band, "{:.1},{:.1} ", x(i), y(p.rating + p.rd));
    }
    for (i, p) in pts.iter().enumerate().rev() {
        let _ = write!(band, "{:.1},{:.1} ", x(i), y(p.rating - p.rd));
    }
    let line: String = pts
        .iter()
        .enumerate()
        .map(|(i, p)| format!("{:.1},{:.1} ", x(i), y(p.rating)))
        .collect();
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" role=\"img\">\
         <rect width=\"{w}\" height=\"{h}\" fill=\"#fafafa\"/>\
         <polygon points=\"{band}\" fill=\"#90caf9\" opacity=\"0.5\"/>\
         <polyline points=\"{line}\" fill=\"none\" stroke=\"#1565c0\" stroke-width=\"2\"/>\
         <line x1=\"{pad}\" x2=\"{}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#999\" stroke-dasharray=\"4\"/>\
         <text x=\"4\" y=\"{:.1}\" font-size=\"11\">{hi:.0}</text>\
         <text x=\"4\" y=\"{:.1}\" font-size=\"11\">{lo:.0}</text>\
         <text x=\"{:.1}\" y=\"{:.1}\" font-size=\"11\">1500</text>\
         <text x=\"{:.1}\" y=\"{}\" font-size=\"11\" text-anchor=\"middle\">matches played: {}</text></svg>",
        w - pad,
        y(1500.0),
        y(1500.0),
        y(hi) + 4.0,
        y(lo),
        w - pad + 2.0,
        y(1500.0) + 4.0,
        w / 2.0,
        h - 8.0,
        pts.len()
    )
}

/// An entrant's page.
pub fn entrant(d: &Detail, ms: &[Match], names: &BTreeMap<i64, String>) -> String {
    let e = &d.entrant;
    let mut b = format!(
        "<p><a href=\"/\">← leaderboard</a></p><h1>{} <small>{} · {:.0} ± {:.0} · {} games, \
         {}–{}–{} · goals {}–{}</small></h1><h2>Rating over time</h2>{}",
        esc(&e.name),
        esc(&e.kind),
        e.rating,
        e.rd,
        e.games,
        e.wins,
        e.draws,
        e.losses,
        e.goals_for,
        e.goals_against,
        rating_plot(d)
    );
    if let Some(o) = &d.backoff {
        let _ = write!(
            b,
            "<p class=\"backoff\">Backed off after {} forfeits or void matches in a row: not \
             seated before {} (Unix ms).</p>",
            o.strikes, o.until_ms
        );
    }
    b.push_str(
        "<h2>Head to head</h2><table><tr><th>games</th><th>opponent</th><th>W</th><th>D</th>\
         <th>L</th><th>goals</th></tr>",
    );
    for r in &d.head_to_head {
        let _ = write!(
            b,
            "<tr><td>{}</td><td><a href=\"/entrants/{}\">{}</a></td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}–{}</td></tr>",
            r.games,
            r.opponent,
            esc(&r.name),
            r.wins,
            r.draws,
            r.losses,
            r.goals_for,
            r.goals_against
        );
    }
    b.push_str("</table><h2>Matches</h2>");
    b.push_str(&matches_table(ms, names));
    shell(&e.name, &b)
}
