//! The Markdown subset descry writes (headings, paragraphs, pipe tables, inline code) as
//! HTML, everything escaped.

/// Escapes text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Inline markup: `code` spans; the rest escaped.
fn inline(s: &str) -> String {
    let mut out = String::new();
    for (k, part) in s.split('`').enumerate() {
        if k % 2 == 1 {
            out.push_str(&format!("<code>{}</code>", escape(part)));
        } else {
            out.push_str(&escape(part));
        }
    }
    out
}

fn cells(line: &str) -> Vec<&str> {
    let t = line.trim().trim_start_matches('|').trim_end_matches('|');
    t.split('|').map(str::trim).collect()
}

fn is_rule(line: &str) -> bool {
    let c = cells(line);
    !c.is_empty() && c.iter().all(|x| !x.is_empty() && x.chars().all(|ch| ch == '-' || ch == ':'))
}

/// Converts `md` to HTML.
pub fn to_html(md: &str) -> String {
    let lines: Vec<&str> = md.lines().collect();
    let mut out = String::new();
    let mut para: Vec<&str> = Vec::new();
    let flush = |para: &mut Vec<&str>, out: &mut String| {
        if !para.is_empty() {
            out.push_str(&format!("<p>{}</p>\n", inline(&para.join(" "))));
            para.clear();
        }
    };
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        let t = line.trim();
        if t.is_empty() {
            flush(&mut para, &mut out);
        } else if let Some(level) = (1..=4).find(|&n| t.starts_with(&format!("{} ", "#".repeat(n)))) {
            flush(&mut para, &mut out);
            out.push_str(&format!("<h{level}>{}</h{level}>\n", inline(t[level + 1..].trim())));
        } else if t.starts_with('|') && i + 1 < lines.len() && is_rule(lines[i + 1]) {
            flush(&mut para, &mut out);
            let right: Vec<bool> = cells(lines[i + 1]).iter().map(|c| c.ends_with(':')).collect();
            let align = |k: usize| if right.get(k).copied().unwrap_or(false) { " class=\"num\"" } else { "" };
            out.push_str("<table>\n<thead><tr>");
            for (k, c) in cells(line).iter().enumerate() {
                out.push_str(&format!("<th{}>{}</th>", align(k), inline(c)));
            }
            out.push_str("</tr></thead>\n<tbody>\n");
            i += 2;
            while i < lines.len() && lines[i].trim().starts_with('|') {
                out.push_str("<tr>");
                for (k, c) in cells(lines[i]).iter().enumerate() {
                    out.push_str(&format!("<td{}>{}</td>", align(k), inline(c)));
                }
                out.push_str("</tr>\n");
                i += 1;
            }
            out.push_str("</tbody>\n</table>\n");
            continue;
        } else {
            para.push(t);
        }
        i += 1;
    }
    flush(&mut para, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headings_tables_and_escaping() {
        let md = "# Title <x>\n\nSome `a<b` text\nwrapped.\n\n| M | v |\n|---|---:|\n| ours | 1.2 ± 0.3 |\n";
        let html = to_html(md);
        assert!(html.contains("<h1>Title &lt;x&gt;</h1>"), "{html}");
        assert!(html.contains("<p>Some <code>a&lt;b</code> text wrapped.</p>"), "{html}");
        assert!(html.contains("<th>M</th><th class=\"num\">v</th>"), "{html}");
        assert!(html.contains("<td>ours</td><td class=\"num\">1.2 ± 0.3</td>"), "{html}");
    }
}
